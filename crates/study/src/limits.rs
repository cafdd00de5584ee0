//! Bounds of the flags the studies and the reference renderer share, and the check that
//! names the flag.

/// Most samples per pixel of a reference (`--spp`): 2²⁰ paths per pixel of even a 160×120
/// image take days on a CPU, and beyond it the Monte Carlo noise is far below any tolerance
/// of the comparisons.
pub const MAX_SPP: u32 = 1 << 20;

/// Most worker threads (`--threads`): beyond the machine's cores more threads only cost
/// memory (a stack each), and a million of them exhausts it.
pub const MAX_THREADS: usize = 1024;

/// Fails unless `value` lies in `min..=max`, naming `flag`.
pub fn check_range<T: PartialOrd + std::fmt::Display>(
    flag: &str,
    value: T,
    min: T,
    max: T,
) -> anyhow::Result<()> {
    if value < min || value > max {
        anyhow::bail!("{flag} {value}: must be in {min}..={max}");
    }
    Ok(())
}
