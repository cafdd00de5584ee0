//! Wavefront OBJ with its material library: the input is the OBJ text, optionally followed by
//! a line [`MTL_MARKER`] and the text of `in.mtl` (which the seeds' `mtllib in.mtl` names;
//! the target writes both files), so that the loader's MTL path is fuzzed as soon as it reads
//! one. Edits are per statement: a number replaced by an edge value (`nan`, `inf`, `1e39`, a
//! coordinate whose cross product overflows, an index of 0, past the vertices or relative
//! before the first), a statement duplicated, removed or added from the dictionary with
//! arguments of its kind (a face of up to a thousand corners among them), lines spliced from
//! another corpus entry.

use super::{int_near, pick, words};
use crate::mutate::Rng;

/// The line that separates the OBJ text from its MTL library in an input.
pub const MTL_MARKER: &str = "#pemlight-fuzz in.mtl";

/// Splits an input into its OBJ and MTL texts (the MTL `None` when there is none).
pub fn split(input: &[u8]) -> (&[u8], Option<&[u8]>) {
    let marker = MTL_MARKER.as_bytes();
    match input.windows(marker.len()).position(|w| w == marker) {
        Some(i) => {
            let rest = &input[i + marker.len()..];
            (&input[..i], Some(rest.strip_prefix(b"\n").unwrap_or(rest)))
        }
        None => (input, None),
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "0.5",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e38",
    "1e39",
    "-1e39",
    "1e-45",
    "922036854775807",
    "1e19",
    "3.4e38",
    "4294967296",
    "2147483648",
];

/// Arguments for a new statement `word`, by kind.
fn arguments(rng: &mut Rng, word: &str, vertices: i64) -> String {
    let index = |rng: &mut Rng| {
        let i = if rng.below(4) == 0 {
            int_near(rng, &[vertices, -vertices, 0, -1])
        } else {
            1 + rng.below(vertices.max(1) as usize) as i64
        };
        match rng.below(4) {
            0 => format!("{i}/{i}"),
            1 => format!("{i}//{i}"),
            2 => format!("{i}/{i}/{i}"),
            _ => i.to_string(),
        }
    };
    let number = |rng: &mut Rng| {
        if rng.below(3) == 0 {
            pick(rng, NUMBERS).unwrap_or(&"0").to_string()
        } else {
            format!("{}", rng.below(2001) as f32 / 1000.0 - 1.0)
        }
    };
    let w = word.trim();
    match w {
        "v" | "vn" | "Ka" | "Kd" | "Ks" | "Ke" | "Tf" => {
            (0..3).map(|_| number(rng)).collect::<Vec<_>>().join(" ")
        }
        "vt" | "vp" => (0..2).map(|_| number(rng)).collect::<Vec<_>>().join(" "),
        "f" | "l" | "p" => {
            let n = *pick(rng, &[3usize, 3, 4, 5, 2, 1, 8, 1000]).unwrap_or(&3);
            (0..n).map(|_| index(rng)).collect::<Vec<_>>().join(" ")
        }
        "Ns" | "Ni" | "d" | "Tr" | "illum" | "Pr" | "Pm" | "Ps" | "Pc" | "Pcr" | "aniso" => {
            number(rng)
        }
        w if w.starts_with("map_") || w == "bump" || w == "disp" || w == "decal" || w == "refl" => {
            let name = *pick(
                rng,
                &["tex.png", "missing.png", "../tex.png", "/dev/zero", ""],
            )
            .unwrap_or(&"");
            let opt = *pick(
                rng,
                &["", "-o 1 1 1 ", "-s nan 1 1 ", "-bm 1e39 ", "-clamp on "],
            )
            .unwrap_or(&"");
            format!("{opt}{name}")
        }
        "mtllib" => pick(rng, &["in.mtl", "missing.mtl", "../in.mtl", "/dev/zero"])
            .unwrap_or(&"")
            .to_string(),
        "usemtl" | "newmtl" => pick(rng, &["red", "blue", "", "a b"])
            .unwrap_or(&"")
            .to_string(),
        _ => number(rng),
    }
}

/// Edits the text of one part (module docs).
fn edit(rng: &mut Rng, text: &mut Vec<String>, donor: &[String], words: &[String]) {
    let vertices = text.iter().filter(|l| l.starts_with("v ")).count() as i64;
    let n = text.len();
    match rng.below(9) {
        0..=3 if n > 0 => {
            // A number of a statement replaced by an edge value.
            let i = rng.below(n);
            let mut fields: Vec<String> = text[i].split_whitespace().map(str::to_string).collect();
            if fields.len() > 1 {
                let k = 1 + rng.below(fields.len() - 1);
                fields[k] = if fields[0] == "f" || fields[0] == "l" || fields[0] == "p" {
                    let parts: Vec<String> = fields[k]
                        .split('/')
                        .map(|p| {
                            if p.is_empty() || rng.below(2) == 0 {
                                p.to_string()
                            } else {
                                int_near(rng, &[vertices, -vertices, 0]).to_string()
                            }
                        })
                        .collect();
                    parts.join("/")
                } else {
                    pick(rng, NUMBERS).unwrap_or(&"0").to_string()
                };
                text[i] = fields.join(" ");
            }
        }
        4 if n > 0 => {
            let i = rng.below(n);
            let line = text[i].clone();
            text.insert(rng.below(n + 1), line);
        }
        5 if n > 0 => {
            text.remove(rng.below(n));
        }
        6 | 7 => {
            let word = pick(rng, words).map_or("v".to_string(), |w| w.trim().to_string());
            let args = arguments(rng, &word, vertices);
            text.insert(rng.below(n + 1), format!("{word} {args}"));
        }
        _ if !donor.is_empty() => {
            let from = rng.below(donor.len());
            let count = 1 + rng.below((donor.len() - from).min(8));
            let at = rng.below(n + 1);
            for (k, l) in donor[from..from + count].iter().enumerate() {
                text.insert(at + k, l.clone());
            }
        }
        _ => {}
    }
}

fn lines(b: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(b)
        .lines()
        .map(str::to_string)
        .collect()
}

/// A mutant of the OBJ (and MTL) input `base` (module docs); `None` when it is not text.
pub fn mutate(rng: &mut Rng, base: &[u8], other: &[u8], tokens: &[Vec<u8>]) -> Option<Vec<u8>> {
    std::str::from_utf8(base).ok()?;
    let words = words(tokens);
    let (obj, mtl) = split(base);
    let (mut obj, mut mtl) = (lines(obj), mtl.map(lines));
    let (other_obj, other_mtl) = split(other);
    let (donor_obj, donor_mtl) = (lines(other_obj), other_mtl.map(lines).unwrap_or_default());
    for _ in 0..1 + rng.below(3) {
        if rng.below(3) == 0 {
            let m = mtl.get_or_insert_with(|| vec!["newmtl red".into(), "Kd 1 0 0".into()]);
            edit(rng, m, &donor_mtl, &words);
            if !obj.iter().any(|l| l.starts_with("mtllib")) {
                obj.insert(0, "mtllib in.mtl".into());
            }
        } else {
            edit(rng, &mut obj, &donor_obj, &words);
        }
    }
    let mut out = obj.join("\n");
    out.push('\n');
    if let Some(m) = mtl {
        out.push_str(MTL_MARKER);
        out.push('\n');
        out.push_str(&m.join("\n"));
        out.push('\n');
    }
    Some(out.into_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mtl_part_splits_off_and_mutants_carry_one() {
        let input = format!("v 0 0 0\nmtllib in.mtl\n{MTL_MARKER}\nnewmtl a\nKd 1 1 1\n");
        let (o, m) = split(input.as_bytes());
        assert_eq!(o, b"v 0 0 0\nmtllib in.mtl\n");
        assert_eq!(m, Some(&b"newmtl a\nKd 1 1 1\n"[..]));
        let mut rng = Rng::new(2);
        let tokens = crate::dict::tokens("obj");
        let with_mtl = (0..200)
            .filter(|_| {
                let m = mutate(
                    &mut rng,
                    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
                    b"",
                    &tokens,
                )
                .unwrap();
                split(&m).1.is_some()
            })
            .count();
        assert!(with_mtl > 50, "{with_mtl}");
    }
}
