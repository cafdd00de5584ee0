//! Edge coverage from LLVM's SanitizerCoverage (inline 8-bit counters), without any C runtime.
//!
//! Built with `-C passes=sancov-module -C llvm-args=-sanitizer-coverage-level=3 -C
//! llvm-args=-sanitizer-coverage-inline-8bit-counters` (`scripts/fuzz.sh`), every edge of
//! every crate increments its own byte in a counters section, inline (no call), and each
//! module's constructor hands the section's bounds to [`__sanitizer_cov_8bit_counters_init`].
//! Built without those flags (the ordinary workspace build), nothing calls it and there are
//! no counters.

use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

/// Most counter ranges kept (the linker merges the modules' sections into one, so every
/// module usually reports the same range).
const MAX_RANGES: usize = 64;

static RANGE_START: [AtomicPtr<u8>; MAX_RANGES] =
    [const { AtomicPtr::new(std::ptr::null_mut()) }; MAX_RANGES];
static RANGE_LEN: [AtomicUsize; MAX_RANGES] = [const { AtomicUsize::new(0) }; MAX_RANGES];
static RANGES: AtomicUsize = AtomicUsize::new(0);

/// Records one module's counters (called by the instrumentation's constructors, before
/// `main`, on one thread).
///
/// # Safety
///
/// `start..stop` must be the bounds of a counters section that lives for the whole program.
#[no_mangle]
pub unsafe extern "C" fn __sanitizer_cov_8bit_counters_init(start: *mut u8, stop: *mut u8) {
    if start.is_null() || stop <= start {
        return;
    }
    let n = RANGES.load(Ordering::Relaxed);
    if (0..n).any(|i| RANGE_START[i].load(Ordering::Relaxed) == start) || n == MAX_RANGES {
        return;
    }
    RANGE_START[n].store(start, Ordering::Relaxed);
    RANGE_LEN[n].store(stop as usize - start as usize, Ordering::Relaxed);
    RANGES.store(n + 1, Ordering::Release);
}

/// The counter ranges.
fn ranges() -> impl Iterator<Item = &'static mut [u8]> {
    (0..RANGES.load(Ordering::Acquire)).map(|i| {
        let p = RANGE_START[i].load(Ordering::Relaxed);
        let n = RANGE_LEN[i].load(Ordering::Relaxed);
        // The sections live for the whole program; the instrumented code only increments
        // them, and the fuzzer reads and clears them between runs.
        unsafe { std::slice::from_raw_parts_mut(p, n) }
    })
}

/// Number of edges instrumented (0 when the binary was built without coverage).
pub fn guards() -> usize {
    ranges().map(|r| r.len()).sum()
}

/// AFL's bucket of a hit count: one bit per range 1, 2, 3, 4–7, 8–15, 16–31, 32–127, 128+.
pub fn bucket(count: u8) -> u8 {
    match count {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 4,
        4..=7 => 8,
        8..=15 => 16,
        16..=31 => 32,
        32..=127 => 64,
        _ => 128,
    }
}

/// What the runs so far have covered: per edge, the buckets seen.
pub struct Virgin {
    seen: Vec<u8>,
    /// Edges hit at least once.
    pub edges: usize,
}

impl Virgin {
    pub fn new() -> Virgin {
        Virgin {
            seen: vec![0; guards()],
            edges: 0,
        }
    }

    /// Folds the counters of the last run in and clears them; whether anything was new.
    pub fn absorb(&mut self) -> bool {
        let mut new = false;
        let mut offset = 0;
        for counters in ranges() {
            let seen = &mut self.seen[offset..offset + counters.len()];
            offset += counters.len();
            let mut i = 0;
            while i < counters.len() {
                // Skip eight untouched counters at a time.
                if i + 8 <= counters.len() {
                    let word = u64::from_ne_bytes(counters[i..i + 8].try_into().unwrap_or([0; 8]));
                    if word == 0 {
                        i += 8;
                        continue;
                    }
                }
                let c = counters[i];
                if c != 0 {
                    let b = bucket(c);
                    if b & !seen[i] != 0 {
                        if seen[i] == 0 {
                            self.edges += 1;
                        }
                        seen[i] |= b;
                        new = true;
                    }
                    counters[i] = 0;
                }
                i += 1;
            }
        }
        new
    }
}

/// Clears the counters (before a run whose coverage should not count).
pub fn clear() {
    for r in ranges() {
        r.fill(0);
    }
}
