//! OpenEXR (single-part): the header's attribute list, the offset table and the chunks.
//! Edits keep the file's layout valid where the edit is not about it: an attribute's value
//! changed by its type (a `box2i` window corner to an edge value, the compression, the line
//! order, a channel's sample type or sampling, a tile description, a float or an int), an
//! attribute removed, duplicated or added from the dictionary; an offset moved, swapped or
//! set to an edge value; a chunk's header (its y coordinate or byte count) or data changed.
//! Offsets are recomputed after every edit that is not about them. Or a fresh valid file of
//! an edge shape: the `exr` crate writes an image of a chosen size (very wide or very tall
//! among them, at most 2¹⁸ pixels), compression, sample type, block layout and content.

use super::{int_near, pick};
use crate::mutate::Rng;

/// One attribute: name, type name, value bytes.
type Attribute = (Vec<u8>, Vec<u8>, Vec<u8>);

/// A parsed single-part EXR.
pub struct Exr {
    version: [u8; 4],
    attributes: Vec<Attribute>,
    offsets: Vec<u64>,
    chunks: Vec<Vec<u8>>,
}

/// Parses a single-part EXR (`None` for anything else: the caller mutates bytes instead).
pub fn parse(bytes: &[u8]) -> Option<Exr> {
    if bytes.get(..4)? != [0x76, 0x2f, 0x31, 0x01] {
        return None;
    }
    let version: [u8; 4] = bytes.get(4..8)?.try_into().ok()?;
    if version[1] & 0x10 != 0 {
        return None; // multi-part
    }
    let mut pos = 8;
    let string = |pos: &mut usize| -> Option<Vec<u8>> {
        let rest = bytes.get(*pos..)?;
        let end = rest.iter().position(|&b| b == 0)?;
        *pos += end + 1;
        Some(rest[..end].to_vec())
    };
    let mut attributes = Vec::new();
    loop {
        let name = string(&mut pos)?;
        if name.is_empty() {
            break;
        }
        let kind = string(&mut pos)?;
        let size = u32::from_le_bytes(bytes.get(pos..pos + 4)?.try_into().ok()?) as usize;
        pos += 4;
        let value = bytes.get(pos..pos.checked_add(size)?)?.to_vec();
        pos += size;
        attributes.push((name, kind, value));
    }
    // The table holds one offset per chunk, and the chunks follow it (in any order): it
    // ends where the lowest offset read so far points.
    let mut offsets: Vec<u64> = Vec::new();
    let mut lowest = bytes.len() as u64;
    let mut at = pos;
    while (at as u64) < lowest {
        let o = u64::from_le_bytes(bytes.get(at..at + 8)?.try_into().ok()?);
        if o < (at + 8) as u64 {
            return None;
        }
        lowest = lowest.min(o);
        offsets.push(o);
        at += 8;
    }
    if offsets.is_empty() {
        return None;
    }
    // Chunks need not lie in table order: each ends where the next one by position starts.
    let mut starts: Vec<usize> = offsets
        .iter()
        .map(|&o| (o as usize).min(bytes.len()))
        .collect();
    starts.sort_unstable();
    let chunks = offsets
        .iter()
        .map(|&o| {
            let start = (o as usize).min(bytes.len());
            let end = starts
                .iter()
                .find(|&&s| s > start)
                .copied()
                .unwrap_or(bytes.len());
            bytes[start..end].to_vec()
        })
        .collect();
    Some(Exr {
        version,
        attributes,
        offsets,
        chunks,
    })
}

/// Writes `exr` back; with `keep_offsets` the table is written as it is, otherwise the
/// offsets are recomputed for the chunks laid end to end.
fn write(exr: &Exr, keep_offsets: bool) -> Vec<u8> {
    let mut out = vec![0x76, 0x2f, 0x31, 0x01];
    out.extend_from_slice(&exr.version);
    for (name, kind, value) in &exr.attributes {
        out.extend_from_slice(name);
        out.push(0);
        out.extend_from_slice(kind);
        out.push(0);
        out.extend_from_slice(&(value.len() as u32).to_le_bytes());
        out.extend_from_slice(value);
    }
    out.push(0);
    let mut at = (out.len() + 8 * exr.chunks.len()) as u64;
    for (i, c) in exr.chunks.iter().enumerate() {
        let o = if keep_offsets {
            exr.offsets.get(i).copied().unwrap_or(at)
        } else {
            at
        };
        out.extend_from_slice(&o.to_le_bytes());
        at += c.len() as u64;
    }
    for c in &exr.chunks {
        out.extend_from_slice(c);
    }
    out
}

/// Edits the value of attribute `i` by its type.
fn edit_value(rng: &mut Rng, kind: &[u8], value: &mut Vec<u8>) {
    let i32_at = |v: &[u8], i: usize| i32::from_le_bytes(v[i..i + 4].try_into().unwrap_or([0; 4]));
    match kind {
        b"box2i" if value.len() == 16 => {
            let k = rng.below(4) * 4;
            let cur = i32_at(value, k) as i64;
            let v = int_near(
                rng,
                &[cur, cur.saturating_mul(2), cur.saturating_mul(64), 0],
            ) as i32;
            value[k..k + 4].copy_from_slice(&v.to_le_bytes());
        }
        b"compression" | b"lineOrder" if value.len() == 1 => {
            value[0] = *pick(rng, &[0u8, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 255]).unwrap_or(&0);
        }
        b"chlist" => {
            // Channels: name\0, pixel type i32, pLinear u8, 3 reserved, xSampling, ySampling.
            let mut channels = Vec::new();
            let mut pos = 0;
            while pos < value.len() && value[pos] != 0 {
                let Some(end) = value[pos..].iter().position(|&b| b == 0) else {
                    return;
                };
                let total = end + 1 + 16;
                let Some(c) = value.get(pos..pos + total) else {
                    return;
                };
                channels.push(c.to_vec());
                pos += total;
            }
            if channels.is_empty() {
                return;
            }
            let c = rng.below(channels.len());
            let name_len = channels[c].iter().position(|&b| b == 0).unwrap_or(0) + 1;
            match rng.below(5) {
                0 => {
                    let t = *pick(rng, &[0i32, 1, 2, 3, -1]).unwrap_or(&1);
                    channels[c][name_len..name_len + 4].copy_from_slice(&t.to_le_bytes());
                }
                1 => {
                    let at = name_len + 8 + 4 * rng.below(2);
                    let s = *pick(rng, &[0i32, 1, 2, 3, 4, 64, 1 << 20, -1]).unwrap_or(&2);
                    channels[c][at..at + 4].copy_from_slice(&s.to_le_bytes());
                }
                2 => {
                    let dup = channels[c].clone();
                    channels.push(dup);
                }
                3 if channels.len() > 1 => {
                    channels.remove(c);
                }
                _ => {
                    let name = *pick(rng, &[&b"R"[..], b"G", b"B", b"A", b"Y", b"Z", b"RY"])
                        .unwrap_or(&&b"R"[..]);
                    let mut n = name.to_vec();
                    n.push(0);
                    n.extend_from_slice(&channels[c][name_len..]);
                    channels[c] = n;
                }
            }
            *value = channels.concat();
            value.push(0);
        }
        b"tiledesc" if value.len() == 9 => {
            if rng.below(3) == 0 {
                value[8] = *pick(rng, &[0u8, 1, 2, 0x10, 0x11, 3, 255]).unwrap_or(&0);
            } else {
                let k = rng.below(2) * 4;
                let v = int_near(rng, &[1, 16, 64]) as u32;
                value[k..k + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        b"int" if value.len() == 4 => {
            let v = int_near(rng, &[i32_at(value, 0) as i64]) as i32;
            value.copy_from_slice(&v.to_le_bytes());
        }
        b"float" if value.len() == 4 => {
            value.copy_from_slice(&(super::float(rng) as f32).to_le_bytes());
        }
        _ if !value.is_empty() => {
            let i = rng.below(value.len());
            value[i] = rng.next() as u8;
        }
        _ => {}
    }
}

/// A fresh valid EXR of an edge shape written by the `exr` crate (module docs).
pub fn generate(rng: &mut Rng) -> Option<Vec<u8>> {
    use exr::prelude::*;
    const SIDES: &[usize] = &[
        1, 2, 3, 5, 8, 16, 31, 64, 255, 256, 1000, 4096, 16384, 32768, 65536,
    ];
    // Each compression with the most pixels whose flat content still fits an input of some
    // kilobytes (the fuzzer drops longer mutants, so larger ones would be made for nothing).
    let ((compression, max_pixels), lines) = pick(
        rng,
        &[
            (Compression::Uncompressed, 1usize << 10, 1usize),
            (Compression::RLE, 1 << 15, 1),
            (Compression::ZIP1, 1 << 18, 1),
            (Compression::ZIP16, 1 << 18, 16),
            (Compression::PIZ, 1 << 18, 32),
            (Compression::PXR24, 1 << 18, 16),
            (Compression::B44, 1 << 13, 32),
            (Compression::B44A, 1 << 13, 32),
        ],
    )
    .map(|&(c, p, lines)| ((c, p), lines))?;
    let mut w = SIDES[rng.below(SIDES.len())];
    let mut h = SIDES[rng.below(SIDES.len())];
    // Within the pixels, and a bounded number of blocks: each is a chunk with a header and an
    // offset, and a PIZ block costs its 8 KiB bitmap and Huffman tables to write, whatever its
    // size (thousands of them took seconds).
    let max_blocks = if compression == Compression::PIZ {
        16
    } else {
        256
    };
    while w * h > max_pixels || h.div_ceil(lines) > max_blocks {
        if (rng.below(2) == 0 && w > 1) || h == 1 {
            w /= 2;
        } else {
            h /= 2;
        }
    }
    let blocks = if rng.below(3) == 0 {
        let mut t = *pick(rng, &[1usize, 8, 16, 64, 256])?;
        while w.div_ceil(t) * h.div_ceil(t) > max_blocks {
            t *= 2;
        }
        Blocks::Tiles(Vec2(t, t))
    } else {
        Blocks::ScanLines
    };
    let line_order = if rng.below(4) == 0 {
        LineOrder::Decreasing
    } else {
        LineOrder::Increasing
    };
    let encoding = Encoding {
        compression,
        blocks,
        line_order,
    };
    // Content: flat (compresses to almost nothing), a spike on a dim background, or noise
    // (only for small images, which it keeps small).
    let pattern = if w * h <= 4096 {
        rng.below(3)
    } else {
        rng.below(2)
    };
    let seed = rng.next();
    let value = move |x: usize, y: usize| -> f32 {
        match pattern {
            0 => 0.25,
            1 if (x, y) == (w / 3, h / 2) => 5e4,
            1 => 0.01,
            _ => {
                let mut s = seed ^ ((x as u64) << 32 | y as u64);
                s ^= s >> 33;
                s = s.wrapping_mul(0xff51_afd7_ed55_8ccd);
                (s >> 40) as f32 / (1u64 << 24) as f32
            }
        }
    };
    // The exr crate's B44 writer panics on some tiled shapes (an index past its block): that
    // is not a finding of the loader, so such a file is just not made.
    let channels = rng.below(3);
    std::panic::catch_unwind(move || write_image(w, h, encoding, channels, value))
        .ok()
        .flatten()
}

/// The image of `generate` written by the `exr` crate: RGB f32, RGB f16 or RGBA f16.
fn write_image(
    w: usize,
    h: usize,
    encoding: exr::prelude::Encoding,
    channels: usize,
    value: impl Fn(usize, usize) -> f32 + Sync,
) -> Option<Vec<u8>> {
    use exr::prelude::*;
    let mut out = std::io::Cursor::new(Vec::new());
    let written = match channels {
        0 => Image::from_encoded_channels(
            (w, h),
            encoding,
            SpecificChannels::rgb(|p: Vec2<usize>| {
                let v = value(p.x(), p.y());
                (v, v * 0.5, v * 0.25)
            }),
        )
        .write()
        .non_parallel()
        .to_buffered(&mut out),
        1 => Image::from_encoded_channels(
            (w, h),
            encoding,
            SpecificChannels::rgb(|p: Vec2<usize>| {
                let v = f16::from_f32(value(p.x(), p.y()));
                (v, v, v)
            }),
        )
        .write()
        .non_parallel()
        .to_buffered(&mut out),
        _ => Image::from_encoded_channels(
            (w, h),
            encoding,
            SpecificChannels::rgba(|p: Vec2<usize>| {
                let v = f16::from_f32(value(p.x(), p.y()));
                (v, v, v, f16::ONE)
            }),
        )
        .write()
        .non_parallel()
        .to_buffered(&mut out),
    };
    written.ok()?;
    Some(out.into_inner())
}

/// A mutant of the EXR `base` (module docs); `None` when it does not parse and no fresh
/// file was asked for.
pub fn mutate(rng: &mut Rng, base: &[u8], tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    if rng.below(8) == 0 {
        return generate(rng);
    }
    let mut exr = parse(base)?;
    let mut keep_offsets = false;
    for _ in 0..1 + rng.below(3) {
        match rng.below(10) {
            0..=3 => {
                let n = exr.attributes.len();
                if n > 0 {
                    let a = &mut exr.attributes[rng.below(n)];
                    let kind = a.1.clone();
                    edit_value(rng, &kind, &mut a.2);
                }
            }
            4 => {
                let n = exr.attributes.len();
                if n > 0 {
                    let i = rng.below(n);
                    if rng.below(2) == 0 {
                        exr.attributes.remove(i);
                    } else {
                        let a = exr.attributes[i].clone();
                        exr.attributes.insert(rng.below(n + 1), a);
                    }
                }
            }
            5 => {
                // An attribute from the dictionary (`name\0type\0`) with a small value.
                let named: Vec<&Vec<u8>> = tokens
                    .iter()
                    .filter(|t| t.iter().filter(|&&b| b == 0).count() == 2)
                    .collect();
                if let Some(t) = pick(rng, &named) {
                    let mut parts = t.split(|&b| b == 0);
                    let (name, kind) = (
                        parts.next().unwrap_or(b"").to_vec(),
                        parts.next().unwrap_or(b"").to_vec(),
                    );
                    let len = *pick(rng, &[0usize, 1, 4, 8, 9, 16, 18])?;
                    let value: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
                    let at = rng.below(exr.attributes.len() + 1);
                    exr.attributes.insert(at, (name, kind, value));
                }
            }
            6 => {
                keep_offsets = true;
                let n = exr.offsets.len();
                let i = rng.below(n);
                match rng.below(4) {
                    0 => exr.offsets.swap(i, rng.below(n)),
                    1 => {
                        let d = int_near(rng, &[8, 16, 1]);
                        exr.offsets[i] = exr.offsets[i].wrapping_add(d as u64);
                    }
                    2 => exr.offsets[i] = int_near(rng, &[base.len() as i64]) as u64,
                    _ => exr.offsets[i] = exr.offsets[rng.below(n)],
                }
            }
            7 | 8 => {
                // A chunk's header: the y (or tile) coordinate or the byte count.
                let n = exr.chunks.len();
                let c = &mut exr.chunks[rng.below(n)];
                let words = (c.len() / 4).min(5);
                if words > 0 {
                    let k = 4 * rng.below(words);
                    let cur = i32::from_le_bytes(c[k..k + 4].try_into().unwrap_or([0; 4])) as i64;
                    let v = int_near(rng, &[cur, c.len() as i64]) as i32;
                    c[k..k + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            _ => {
                let n = exr.chunks.len();
                let c = &mut exr.chunks[rng.below(n)];
                if c.len() > 8 {
                    let i = 8 + rng.below(c.len() - 8);
                    c[i] ^= 1 << rng.below(8);
                }
            }
        }
    }
    Some(write(&exr, keep_offsets))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_round_trip_and_generated_files_are_valid() {
        let mut rng = Rng::new(9);
        let dir = tempfile::tempdir().unwrap();
        let (mut wide, mut made) = (0, 0);
        for _ in 0..40 {
            // A shape the exr crate's writer cannot make (its B44 panic) gives `None`.
            let Some(f) = generate(&mut rng) else {
                continue;
            };
            made += 1;
            let exr = parse(&f).unwrap();
            // Written back with the chunks in table order (a decreasing line order stores
            // them the other way round), the file still reads, with the same pixels.
            let again = write(&exr, false);
            assert!(
                again.len() == f.len(),
                "{} vs {} bytes",
                again.len(),
                f.len()
            );
            let read = |b: &[u8]| {
                let p = dir.path().join("x.exr");
                std::fs::write(&p, b).unwrap();
                pemlight_core::env::load_equirect(&p, false).map(|(img, _)| img.data)
            };
            assert_eq!(read(&again).ok(), read(&f).ok());
            let meta = exr::meta::MetaData::read_from_buffered(f.as_slice(), false).unwrap();
            let size = meta.headers[0].layer_size;
            wide += (size.width() >= 16 * size.height().max(1)) as usize;
        }
        assert!(made >= 30, "only {made} of 40 files made");
        assert!(wide > 0, "no wide shapes generated");
    }
}
