//! The mutator: stacked byte-level edits (AFL's havoc), number and token insertion for the
//! text formats, and splicing with another corpus entry.

/// xorshift64* random numbers.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }

    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Values that break size checks: zero, one, powers of two and their neighbours, signed
/// extremes.
const INTERESTING: &[u64] = &[
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x100,
    0x7fff,
    0x8000,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    0x7fff_ffff_ffff_ffff,
    0xffff_ffff_ffff_ffff,
];

/// Numbers as text, for the text formats.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "65536",
    "2147483648",
    "4294967295",
    "4294967296",
    "1e38",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "1e-45",
    "999999999999999999999",
    "-0",
    "0.5",
];

/// The mutator of one target: its dictionary (tokens of its seeds) and its bound on length.
pub struct Mutator {
    pub max_len: usize,
    dictionary: Vec<Vec<u8>>,
}

impl Mutator {
    /// A mutator whose dictionary holds the format's `tokens` (`fuzz/dict/`) and the words
    /// of `seeds` (runs of 2 to 24 letters, digits, `_`, `-` or `.`, also with their
    /// quotes).
    pub fn new(seeds: &[Vec<u8>], tokens: &[Vec<u8>], max_len: usize) -> Mutator {
        let mut dictionary: Vec<Vec<u8>> = tokens.to_vec();
        for s in seeds {
            let mut i = 0;
            while i < s.len() {
                let word = |b: u8| b.is_ascii_alphanumeric() || b"_-.".contains(&b);
                if word(s[i]) {
                    let start = i;
                    while i < s.len() && word(s[i]) {
                        i += 1;
                    }
                    let (a, b) = (start.saturating_sub(1), (i + 1).min(s.len()));
                    for w in [&s[start..i], &s[a..b]] {
                        if (2..=24).contains(&w.len()) && !dictionary.iter().any(|d| d == w) {
                            dictionary.push(w.to_vec());
                        }
                    }
                } else {
                    i += 1;
                }
            }
        }
        dictionary.truncate(4096);
        Mutator {
            max_len,
            dictionary,
        }
    }

    /// A mutant of `base` (`other`: another corpus entry to splice with).
    pub fn mutate(&self, rng: &mut Rng, base: &[u8], other: &[u8]) -> Vec<u8> {
        let mut d = base.to_vec();
        let stack = 1 << rng.below(5);
        for _ in 0..stack {
            self.one(rng, &mut d, other);
        }
        d.truncate(self.max_len);
        d
    }

    /// `base` with one byte-level edit (on top of a structure-aware mutant).
    pub fn light(&self, rng: &mut Rng, base: &[u8]) -> Vec<u8> {
        let mut d = base.to_vec();
        self.one(rng, &mut d, &[]);
        d.truncate(self.max_len);
        d
    }

    fn one(&self, rng: &mut Rng, d: &mut Vec<u8>, other: &[u8]) {
        let len = d.len();
        match rng.below(13) {
            0 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                d[i] = rng.next() as u8;
            }
            2 if len > 0 => {
                let i = rng.below(len);
                d[i] = d[i].wrapping_add((rng.below(35) as u8).wrapping_sub(17));
            }
            3 => {
                // An interesting value of 1, 2, 4 or 8 bytes, either endianness.
                let width = 1 << rng.below(4);
                if len >= width {
                    let v = INTERESTING[rng.below(INTERESTING.len())];
                    let bytes = if rng.below(2) == 0 {
                        v.to_le_bytes()
                    } else {
                        v.to_be_bytes()
                    };
                    let i = rng.below(len - width + 1);
                    let src = if rng.below(2) == 0 {
                        &bytes[..width]
                    } else {
                        &bytes[8 - width..]
                    };
                    d[i..i + width].copy_from_slice(src);
                }
            }
            4 if len > 1 => {
                // Delete a block.
                let n = 1 + rng.below(len.min(64));
                let i = rng.below(len - n + 1);
                d.drain(i..i + n);
            }
            5 if len > 0 => {
                // Duplicate a block elsewhere.
                let n = 1 + rng.below(len.min(64));
                let from = rng.below(len - n + 1);
                let block = d[from..from + n].to_vec();
                let at = rng.below(len + 1);
                d.splice(at..at, block);
            }
            6 if len > 0 => {
                // Overwrite a block with another part of the input.
                let n = 1 + rng.below(len.min(32));
                let from = rng.below(len - n + 1);
                let to = rng.below(len - n + 1);
                let block = d[from..from + n].to_vec();
                d[to..to + n].copy_from_slice(&block);
            }
            7 => {
                // Insert random bytes.
                let n = 1 + rng.below(16);
                let at = rng.below(len + 1);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                d.splice(at..at, bytes);
            }
            8 | 9 if !self.dictionary.is_empty() => {
                // Insert or overwrite with a dictionary word.
                let w = &self.dictionary[rng.below(self.dictionary.len())];
                let at = rng.below(len + 1);
                if rng.below(2) == 0 || at + w.len() > len {
                    d.splice(at..at, w.iter().copied());
                } else {
                    d[at..at + w.len()].copy_from_slice(w);
                }
            }
            10 => {
                // Replace a number in the text (or insert one) by an edge value.
                let n = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
                let digits: Vec<usize> = (0..len).filter(|&i| d[i].is_ascii_digit()).collect();
                if digits.is_empty() {
                    let at = rng.below(len + 1);
                    d.splice(at..at, n.iter().copied());
                } else {
                    let mut s = digits[rng.below(digits.len())];
                    while s > 0 && (d[s - 1].is_ascii_digit() || d[s - 1] == b'.') {
                        s -= 1;
                    }
                    let mut e = s;
                    while e < len && (d[e].is_ascii_digit() || d[e] == b'.') {
                        e += 1;
                    }
                    d.splice(s..e, n.iter().copied());
                }
            }
            11 if !other.is_empty() => {
                // Splice: our head, the other's tail.
                let cut = rng.below(len + 1);
                let from = rng.below(other.len());
                d.truncate(cut);
                d.extend_from_slice(&other[from..]);
            }
            12 if len > 0 => {
                // Truncate.
                let keep = rng.below(len);
                d.truncate(keep);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutants_stay_within_the_length_bound_and_vary() {
        let seed = b"ply\nformat ascii 1.0\nelement vertex 3\n".to_vec();
        let m = Mutator::new(std::slice::from_ref(&seed), &[], 48);
        assert!(m.dictionary.iter().any(|w| w == b"vertex"));
        let mut rng = Rng::new(7);
        let mut distinct = std::collections::HashSet::new();
        for _ in 0..2000 {
            let d = m.mutate(&mut rng, &seed, b"element face 1\n");
            assert!(d.len() <= 48);
            distinct.insert(d);
        }
        assert!(distinct.len() > 1000, "{} distinct mutants", distinct.len());
    }

    #[test]
    fn buckets_are_single_bits() {
        for c in 1..=255u8 {
            assert_eq!(crate::coverage::bucket(c).count_ones(), 1, "{c}");
        }
        assert_eq!(crate::coverage::bucket(0), 0);
    }
}
