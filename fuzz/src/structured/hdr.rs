//! Radiance RGBE (`.hdr`): header lines, the resolution line and the scanlines. Edits: a
//! header line replaced, removed, duplicated or added from the dictionary (`FORMAT=`,
//! `EXPOSURE=` with an edge number, …); the resolution's numbers set to edge values or its
//! axes reordered, with the scanlines either kept (so they no longer match) or written
//! afresh for the new size; a run-length code or a byte of the scanlines changed. Or a fresh
//! valid file of an edge shape (very wide or very tall), flat, with a spike or noisy, in
//! per-component run-length encoding (widths 8 to 32767) or flat pixels.

use super::{int_near, pick, words};
use crate::mutate::Rng;

/// A parsed HDR file: header lines (without their newlines), the resolution line's four
/// fields, and the scanline bytes.
struct Hdr {
    header: Vec<Vec<u8>>,
    resolution: [String; 4],
    data: Vec<u8>,
}

fn parse(bytes: &[u8]) -> Option<Hdr> {
    let end = bytes.windows(2).position(|w| w == b"\n\n")?;
    let header: Vec<Vec<u8>> = bytes[..end]
        .split(|&b| b == b'\n')
        .map(<[u8]>::to_vec)
        .collect();
    let rest = &bytes[end + 2..];
    let line_end = rest.iter().position(|&b| b == b'\n')?;
    let line = std::str::from_utf8(&rest[..line_end]).ok()?;
    let fields: Vec<&str> = line.split_whitespace().collect();
    let resolution: [String; 4] = match fields.as_slice() {
        [a, b, c, d] => [a.to_string(), b.to_string(), c.to_string(), d.to_string()],
        _ => return None,
    };
    Some(Hdr {
        header,
        resolution,
        data: rest[line_end + 1..].to_vec(),
    })
}

fn write(h: &Hdr) -> Vec<u8> {
    let mut out = h.header.join(&b'\n');
    out.extend_from_slice(b"\n\n");
    out.extend_from_slice(h.resolution.join(" ").as_bytes());
    out.push(b'\n');
    out.extend_from_slice(&h.data);
    out
}

/// RGBE of a linear value (grey).
fn rgbe(v: f32) -> [u8; 4] {
    if v < 1e-32 {
        return [0; 4];
    }
    let e = v.log2().floor() as i32 + 1;
    let m = (v * 256.0 / 2f32.powi(e)) as u8;
    [m, m, m, (e + 128).clamp(0, 255) as u8]
}

/// Scanlines of `w × h` pixels: `pattern` 0 flat, 1 a spike on a dim background, 2 noise;
/// per-component run-length encoded where the width allows (8 to 32767), else flat pixels.
fn scanlines(rng: &mut Rng, w: usize, h: usize, pattern: usize) -> Vec<u8> {
    let mut out = Vec::new();
    if w == 0 || w.saturating_mul(h) > 1 << 20 {
        return out;
    }
    for y in 0..h {
        let px: Vec<[u8; 4]> = (0..w)
            .map(|x| match pattern {
                0 => rgbe(0.3),
                1 if (x, y) == (w / 3, h / 2) => rgbe(3e4),
                1 => rgbe(0.02),
                _ => [
                    rng.next() as u8,
                    rng.next() as u8,
                    rng.next() as u8,
                    120 + rng.below(16) as u8,
                ],
            })
            .collect();
        if (8..32768).contains(&w) {
            out.extend_from_slice(&[2, 2, (w >> 8) as u8, (w & 0xff) as u8]);
            for c in 0..4 {
                let mut x = 0;
                while x < w {
                    let mut run = 1;
                    while x + run < w && run < 127 && px[x + run][c] == px[x][c] {
                        run += 1;
                    }
                    if run >= 3 {
                        out.extend_from_slice(&[128 + run as u8, px[x][c]]);
                        x += run;
                    } else {
                        let n = (w - x).min(128).min(2);
                        out.push(n as u8);
                        out.extend(px[x..x + n].iter().map(|p| p[c]));
                        x += n;
                    }
                }
            }
        } else {
            out.extend(px.iter().flatten());
        }
    }
    out
}

/// A shape for a fresh file: wide, tall or small, within about 15 KB of scanlines.
fn shape(rng: &mut Rng) -> (usize, usize) {
    const SIDES: &[usize] = &[1, 2, 7, 8, 9, 64, 127, 128, 1000, 4096, 16384, 32767, 32768];
    let w = SIDES[rng.below(SIDES.len())];
    let mut h = SIDES[rng.below(SIDES.len())];
    // A flat RLE scanline is about w/16 bytes, a flat unencoded one 4w.
    let per_line = if (8..32768).contains(&w) {
        4 + w / 16 + 8
    } else {
        4 * w
    };
    while h > 1 && per_line * h > 15_000 {
        h /= 2;
    }
    (w, h)
}

/// A mutant of the HDR `base` (module docs), or `None` when it does not parse.
pub fn mutate(rng: &mut Rng, base: &[u8], tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    let words = words(tokens);
    let fresh = rng.below(8) == 0;
    let mut h = if fresh {
        Hdr {
            header: vec![b"#?RADIANCE".to_vec(), b"FORMAT=32-bit_rle_rgbe".to_vec()],
            resolution: ["-Y".into(), "1".into(), "+X".into(), "1".into()],
            data: Vec::new(),
        }
    } else {
        parse(base)?
    };
    if fresh {
        let (w, height) = shape(rng);
        h.resolution[1] = height.to_string();
        h.resolution[3] = w.to_string();
        let pattern = if w * height <= 512 {
            rng.below(3)
        } else {
            rng.below(2)
        };
        h.data = scanlines(rng, w, height, pattern);
        return Some(write(&h));
    }
    for _ in 0..1 + rng.below(3) {
        match rng.below(8) {
            0 | 1 => {
                let n = h.header.len();
                let i = 1 + rng.below(n.max(1));
                let line = match rng.below(3) {
                    0 => format!("EXPOSURE={}", super::float(rng)),
                    1 => format!(
                        "FORMAT={}",
                        pick(rng, &["32-bit_rle_xyze", "32-bit_rle_rgbe", "", "x"])?
                    ),
                    _ => pick(rng, &words)?.trim_end_matches('\n').to_string(),
                };
                match rng.below(3) {
                    0 if i < n => h.header[i] = line.into_bytes(),
                    1 if i < n => {
                        h.header.remove(i);
                    }
                    _ => h.header.insert(i.min(n), line.into_bytes()),
                }
            }
            2 | 3 => {
                let k = 1 + 2 * rng.below(2);
                let cur: i64 = h.resolution[k].parse().unwrap_or(1);
                h.resolution[k] = int_near(rng, &[cur, cur.saturating_mul(2), 0]).to_string();
                if rng.below(2) == 0 {
                    let (hh, w) = (
                        h.resolution[1].parse::<usize>().unwrap_or(0),
                        h.resolution[3].parse::<usize>().unwrap_or(0),
                    );
                    if hh > 0 && w > 0 && hh.saturating_mul(w) <= 1 << 16 {
                        let pattern = rng.below(3);
                        h.data = scanlines(rng, w, hh, pattern);
                    }
                }
            }
            4 => {
                let axes = pick(
                    rng,
                    &[
                        ["-Y", "+X"],
                        ["+Y", "+X"],
                        ["-Y", "-X"],
                        ["+X", "-Y"],
                        ["-X", "+Y"],
                    ],
                )?;
                h.resolution[0] = axes[0].into();
                h.resolution[2] = axes[1].into();
            }
            5 | 6 if !h.data.is_empty() => {
                let i = rng.below(h.data.len());
                h.data[i] = *pick(rng, &[0u8, 1, 2, 127, 128, 129, 255])?;
            }
            _ => {
                let keep = rng.below(h.data.len() + 1);
                h.data.truncate(keep);
            }
        }
    }
    Some(write(&h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_files_decode_with_their_size() {
        let mut rng = Rng::new(5);
        for _ in 0..40 {
            let (w, h) = shape(&mut rng);
            let mut f = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n".to_vec();
            f.extend_from_slice(format!("-Y {h} +X {w}\n").as_bytes());
            let pattern = rng.below(2);
            f.extend(scanlines(&mut rng, w, h, pattern));
            use image::ImageDecoder;
            let d = image::codecs::hdr::HdrDecoder::new(f.as_slice()).unwrap();
            assert_eq!(d.dimensions(), (w as u32, h as u32));
            let mut out = vec![0u8; d.total_bytes() as usize];
            d.read_image(&mut out).unwrap();
            assert!(parse(&f).is_some());
        }
    }
}
