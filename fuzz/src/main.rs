//! `pemlight-fuzz`: coverage-guided fuzzing of pemlight's loaders on stable Rust, with no
//! tool beyond rustc (`scripts/fuzz.sh` builds it with LLVM's SanitizerCoverage and runs it).
//!
//! ```text
//! pemlight-fuzz run TARGET [--seconds S] [--runs N] [--corpus DIR] [--artifacts DIR]
//!                          [--max-len BYTES] [--budget-mib M] [--hang-ms T] [--seed X]
//!                          [--mutator structured|bytes] [--keep-going]
//! pemlight-fuzz replay TARGET FILE...
//! pemlight-fuzz sample TARGET N DIR
//! pemlight-fuzz seeds DIR
//! pemlight-fuzz targets
//! ```
//!
//! `run` loads the target's seeds (`fuzz/corpus/TARGET/`) and, with `--corpus`, the inputs of
//! earlier runs, then mutates inputs and keeps those that reach new edges (or new hit-count
//! buckets) until the time or the run count is spent. A panic or a fatal signal, a run longer
//! than `--hang-ms` and an allocation that takes a run beyond `--budget-mib` above what was
//! live before it are findings: the input is saved as `ARTIFACTS/{crash,hang,alloc}-TARGET`
//! and the process exits with status 71, 72 or 73. `replay` runs given inputs once under the
//! same checks (to reproduce a finding, or as a regression check). Targets: [`TARGETS`].
//!
//! Mutation is structure-aware by default ([`structured`]: four in five mutants edit the
//! parsed structure of the format and write it back consistently; the rest, and every base
//! that does not parse, get the byte-level edits of [`mutate`], with the format's dictionary
//! from `fuzz/dict/`). `--mutator bytes` uses the byte-level edits alone, as before the
//! structure-aware ones existed, for comparison. The closing line counts the runs whose input
//! got past the format's header ([`targets::Target::past_header`]) and those that loaded.
//! `--keep-going` (for long runs) records a panic as a finding, saved as
//! `crash-TARGET-LOCATION` once per distinct panic location, and goes on; the run still
//! fails at the end (status 71) when it found any. Hangs, aborts and allocations over the
//! budget always end the run.

mod coverage;
mod dict;
mod guard;
mod mutate;
mod seeds;
mod structured;
mod targets;

use mutate::{Mutator, Rng};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};
use targets::{Target, TARGETS};

#[global_allocator]
static ALLOC: guard::CountingAlloc = guard::CountingAlloc;

/// Default bound on an input's length: every format's seeds are under 3 KiB, and decoders
/// that check declared sizes against the bytes present are fully exercised by small files.
const DEFAULT_MAX_LEN: usize = 16 << 10;

/// Default allocation budget of one run, MiB: the loaders must refuse, before allocating,
/// anything a file of at most [`DEFAULT_MAX_LEN`] bytes cannot back; the largest legitimate
/// allocation of such a file (a run-length encoded image of 16 KiB decoding to some
/// megapixels, a mesh with its derived normals) stays far below.
const DEFAULT_BUDGET_MIB: usize = 256;

/// Default time limit of one run, ms: a loader answers a small file in milliseconds; the
/// limit leaves room for a loaded two-core machine.
const DEFAULT_HANG_MS: u64 = 2000;

struct Options {
    seconds: Option<f64>,
    runs: Option<u64>,
    corpus: Option<PathBuf>,
    artifacts: PathBuf,
    max_len: usize,
    budget_mib: usize,
    hang_ms: u64,
    seed: u64,
    /// Byte-level mutation only (`--mutator bytes`).
    bytes_only: bool,
    keep_going: bool,
}

fn usage() -> String {
    format!(
        "usage: pemlight-fuzz run TARGET [--seconds S] [--runs N] [--corpus DIR] \
         [--artifacts DIR] [--max-len BYTES] [--budget-mib M] [--hang-ms T] [--seed X] \
         [--mutator structured|bytes] [--keep-going]\n       \
         pemlight-fuzz replay TARGET FILE...\n       pemlight-fuzz sample TARGET N DIR\n       \
         pemlight-fuzz seeds DIR\n       \
         pemlight-fuzz targets\ntargets: {}",
        TARGETS.join(", ")
    )
}

fn parse_options(args: &[String]) -> Result<(Options, Vec<String>), String> {
    let mut o = Options {
        seconds: None,
        runs: None,
        corpus: None,
        artifacts: Path::new(env!("CARGO_MANIFEST_DIR")).join("artifacts"),
        max_len: DEFAULT_MAX_LEN,
        budget_mib: DEFAULT_BUDGET_MIB,
        hang_ms: DEFAULT_HANG_MS,
        seed: 0x5eed,
        bytes_only: false,
        keep_going: false,
    };
    let mut rest = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |flag: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{flag} needs a value"))
        };
        let num = |flag: &str, v: String| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("{flag} {v}: expected a non-negative number"))
        };
        match a.as_str() {
            "--seconds" => o.seconds = Some(num(a, value(a)?)?),
            "--runs" => o.runs = Some(num(a, value(a)?)? as u64),
            "--corpus" => o.corpus = Some(PathBuf::from(value(a)?)),
            "--artifacts" => o.artifacts = PathBuf::from(value(a)?),
            "--max-len" => o.max_len = (num(a, value(a)?)? as usize).clamp(1, 1 << 24),
            "--budget-mib" => o.budget_mib = (num(a, value(a)?)? as usize).max(1),
            "--hang-ms" => o.hang_ms = (num(a, value(a)?)? as u64).max(1),
            "--seed" => o.seed = num(a, value(a)?)? as u64,
            "--mutator" => {
                o.bytes_only = match value(a)?.as_str() {
                    "bytes" => true,
                    "structured" => false,
                    v => return Err(format!("--mutator {v}: expected structured or bytes")),
                }
            }
            "--keep-going" => o.keep_going = true,
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => rest.push(s.to_string()),
        }
    }
    Ok((o, rest))
}

/// The files of `dir` (sorted by name; none when it does not exist).
fn read_dir_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<(PathBuf, Vec<u8>)> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter_map(|p| std::fs::read(&p).ok().map(|b| (p, b)))
        .collect();
    files.sort();
    files
}

fn seeds_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("corpus")
        .join(target)
}

/// Set while a header probe runs: its parsers' panics are not findings and are not printed.
pub static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Where the last panic happened (`file:line`), set by the panic hook of [`install_hook`].
static LAST_PANIC: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());

/// A panic hook that records the panic's location and prints each distinct location and
/// message once (a long run with `--keep-going` meets the same panic many times).
fn install_hook() {
    let seen = std::sync::Mutex::new(std::collections::HashSet::<String>::new());
    std::panic::set_hook(Box::new(move |info| {
        if QUIET.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        let at = info.location().map_or("unknown".to_string(), |l| {
            format!("{}:{}", l.file(), l.line())
        });
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        if seen.lock().is_ok_and(|mut s| s.insert(at.clone())) {
            eprintln!("pemlight-fuzz: panicked at {at}: {message}");
            if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
                eprintln!("{}", std::backtrace::Backtrace::force_capture());
            }
        }
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = at;
        }
    }));
}

/// What one run of a target said, and whether it panicked (where).
enum Ran {
    Said(String),
    Panicked(String),
}

/// Runs `input` on `target` under the guards; a panic is returned with its location (the
/// caller saves the input: [`crash`]).
fn execute_once(target: &Target, input: &[u8]) -> Ran {
    guard::begin(input);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target.run(input)));
    guard::end();
    match result {
        Ok(Ok(said)) => Ran::Said(said),
        Ok(Err(e)) => {
            eprintln!("pemlight-fuzz: cannot write the input to the scratch folder: {e}");
            std::process::exit(2);
        }
        Err(_) => Ran::Panicked(LAST_PANIC.lock().map(|s| s.clone()).unwrap_or_default()),
    }
}

/// Saves a crashing input as `ARTIFACTS/crash-TARGET` (or `crash-TARGET-SUFFIX`) and says so.
fn crash(target: &Target, input: &[u8], artifacts: &Path, suffix: Option<&str>) -> PathBuf {
    let name = match suffix {
        Some(s) => format!("crash-{}-{s}", target.name()),
        None => format!("crash-{}", target.name()),
    };
    let path = artifacts.join(name);
    let _ = std::fs::write(&path, input);
    eprintln!(
        "pemlight-fuzz: crash: {} panicked on an input of {} bytes, saved as {}",
        target.name(),
        input.len(),
        path.display()
    );
    path
}

/// Runs `input` on `target` under the guards and returns what the loader said; a panic is a
/// finding (saved, exit 71).
fn execute(target: &Target, input: &[u8], artifacts: &Path) -> String {
    match execute_once(target, input) {
        Ran::Said(said) => said,
        Ran::Panicked(_) => {
            crash(target, input, artifacts, None);
            std::process::exit(guard::EXIT_CRASH);
        }
    }
}

/// A file-name-safe short form of a panic location (`gltf-1.4.1/src/mesh/mod.rs:430` →
/// `mesh-mod.rs-430`).
fn location_tag(at: &str) -> String {
    let tail: Vec<&str> = at.rsplit(['/', '\\']).take(2).collect();
    let tag: String = tail
        .iter()
        .rev()
        .cloned()
        .collect::<Vec<_>>()
        .join("-")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' {
                c
            } else {
                '-'
            }
        })
        .collect();
    if tag.is_empty() {
        "unknown".into()
    } else {
        tag
    }
}

fn fuzz(name: &str, o: &Options) -> Result<(), String> {
    if coverage::guards() == 0 {
        return Err(
            "this binary was built without coverage instrumentation; build and run it \
                    with scripts/fuzz.sh"
                .into(),
        );
    }
    std::fs::create_dir_all(&o.artifacts).map_err(|e| format!("{}: {e}", o.artifacts.display()))?;
    let target = Target::new(name, &scratch_dir())?;
    guard::install(
        &o.artifacts,
        name,
        o.budget_mib << 20,
        Duration::from_millis(o.hang_ms),
    );
    let seeds = read_dir_files(&seeds_dir(name));
    if seeds.is_empty() {
        return Err(format!("no seeds in {}", seeds_dir(name).display()));
    }
    let mut initial: Vec<Vec<u8>> = seeds.iter().map(|(_, b)| b.clone()).collect();
    if let Some(dir) = &o.corpus {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        initial.extend(read_dir_files(dir).into_iter().map(|(_, b)| b));
    }
    let tokens = dict::tokens(name);
    let mutator = Mutator::new(&initial, &tokens, o.max_len);
    let mut virgin = coverage::Virgin::new();
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    coverage::clear();
    for input in initial {
        let _ = execute(&target, &input, &o.artifacts);
        if virgin.absorb() || corpus.is_empty() {
            corpus.push(input);
        }
    }
    let kept_initial = corpus.len();
    let mut rng = Rng::new(o.seed ^ (std::process::id() as u64) << 32);
    let start = Instant::now();
    let mut last_report = start;
    let mut runs = 0u64;
    let (mut past_header, mut loaded, mut structured_runs) = (0u64, 0u64, 0u64);
    let mut crashes: std::collections::BTreeMap<String, (u64, PathBuf)> = Default::default();
    let deadline = o.seconds.map(Duration::from_secs_f64);
    loop {
        if o.runs.is_some_and(|n| runs >= n) || deadline.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        // Newer entries (deeper coverage) are picked more often.
        let pick = if rng.below(2) == 0 {
            corpus.len() - 1 - rng.below(corpus.len().min(16))
        } else {
            rng.below(corpus.len())
        };
        let other = &corpus[rng.below(corpus.len())];
        // The guards cover the mutators and the header probe too (a harness that loops
        // forever or allocates without bound is caught like a loader; the base is saved).
        guard::begin_harness(&corpus[pick]);
        let structured = if o.bytes_only || rng.below(5) == 0 {
            None
        } else {
            // A base that does not parse (a byte-level mutant) is replaced by a seed, which
            // does; a mutator's own panic (a bug of the harness, not of a loader) falls back
            // to byte mutation.
            let seed = &corpus[rng.below(kept_initial.max(1))];
            let attempt = |base: &[u8], rng: &mut Rng| {
                QUIET.store(true, std::sync::atomic::Ordering::Relaxed);
                let m = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    structured::mutate(name, rng, base, other, &tokens)
                }))
                .ok()
                .flatten();
                QUIET.store(false, std::sync::atomic::Ordering::Relaxed);
                m
            };
            attempt(&corpus[pick], &mut rng)
                .or_else(|| attempt(seed, &mut rng))
                .filter(|m| m.len() <= o.max_len)
                .map(|m| {
                    if rng.below(8) == 0 {
                        mutator.light(&mut rng, &m)
                    } else {
                        m
                    }
                })
        };
        structured_runs += structured.is_some() as u64;
        let input = structured.unwrap_or_else(|| mutator.mutate(&mut rng, &corpus[pick], other));
        guard::begin_harness(&input);
        past_header += target.past_header(&input) as u64;
        guard::end();
        match execute_once(&target, &input) {
            Ran::Said(said) => loaded += (said == "loaded") as u64,
            Ran::Panicked(at) => {
                if !o.keep_going {
                    crash(&target, &input, &o.artifacts, None);
                    std::process::exit(guard::EXIT_CRASH);
                }
                let entry = crashes.entry(at.clone()).or_insert_with(|| {
                    let p = crash(&target, &input, &o.artifacts, Some(&location_tag(&at)));
                    (0, p)
                });
                entry.0 += 1;
            }
        }
        runs += 1;
        if virgin.absorb() {
            if let Some(dir) = &o.corpus {
                let _ = std::fs::write(dir.join(format!("{:016x}", fnv(&input))), &input);
            }
            corpus.push(input);
        }
        if last_report.elapsed() >= Duration::from_secs(10) {
            last_report = Instant::now();
            eprintln!(
                "pemlight-fuzz {name}: {runs} runs, {:.0}/s, corpus {}, edges {}, live {} KiB",
                runs as f64 / start.elapsed().as_secs_f64(),
                corpus.len(),
                virgin.edges,
                guard::live_bytes() >> 10
            );
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let share = |n: u64| 100.0 * n as f64 / runs.max(1) as f64;
    let findings = if crashes.is_empty() {
        "no findings".to_string()
    } else {
        let list: Vec<String> = crashes
            .iter()
            .map(|(at, (n, p))| format!("{at} ({n}×, {})", p.display()))
            .collect();
        format!("{} distinct panic(s): {}", crashes.len(), list.join("; "))
    };
    println!(
        "pemlight-fuzz {name}: {runs} runs in {secs:.0} s ({:.0}/s), {} mutator, {:.1} % \
         structured; past the header {past_header} ({:.1} %), loaded {loaded} ({:.1} %); corpus \
         {} ({kept_initial} from seeds and earlier runs), {} edges of {}, {findings}",
        runs as f64 / secs.max(1e-9),
        if o.bytes_only {
            "byte"
        } else {
            "structure-aware"
        },
        share(structured_runs),
        share(past_header),
        share(loaded),
        corpus.len(),
        virgin.edges,
        coverage::guards()
    );
    if crashes.is_empty() {
        Ok(())
    } else {
        std::process::exit(guard::EXIT_CRASH)
    }
}

fn replay(name: &str, files: &[String], o: &Options) -> Result<(), String> {
    std::fs::create_dir_all(&o.artifacts).map_err(|e| format!("{}: {e}", o.artifacts.display()))?;
    let target = Target::new(name, &scratch_dir())?;
    guard::install(
        &o.artifacts,
        name,
        o.budget_mib << 20,
        Duration::from_millis(o.hang_ms),
    );
    for f in files {
        let input = std::fs::read(f).map_err(|e| format!("{f}: {e}"))?;
        let t = Instant::now();
        let past = target.past_header(&input);
        let said = execute(&target, &input, &o.artifacts);
        println!(
            "{f}: {said} (past the header: {past}, {:.1} ms)",
            t.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(())
}

/// Writes `n` structure-aware mutants of `target`'s seeds (or of the file `base`) into `dir`
/// (`sample-K`), to look at what the mutators make or to time the loader on them with
/// `replay`; a mutant that takes more than a second to make is named on stderr.
fn sample(name: &str, n: usize, dir: &Path, base: Option<&String>) -> Result<(), String> {
    let seeds: Vec<Vec<u8>> = match base {
        Some(f) => vec![std::fs::read(f).map_err(|e| format!("{f}: {e}"))?],
        None => read_dir_files(&seeds_dir(name))
            .into_iter()
            .map(|(_, b)| b)
            .collect(),
    };
    if seeds.is_empty() {
        return Err(format!("no seeds in {}", seeds_dir(name).display()));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let tokens = dict::tokens(name);
    let mut rng = Rng::new(0x5eed);
    let mut written = 0;
    for _ in 0..n.saturating_mul(4) {
        let base = &seeds[rng.below(seeds.len())];
        let other = &seeds[rng.below(seeds.len())];
        QUIET.store(true, std::sync::atomic::Ordering::Relaxed);
        let t = Instant::now();
        let m = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            structured::mutate(name, &mut rng, base, other, &tokens)
        }))
        .ok()
        .flatten();
        QUIET.store(false, std::sync::atomic::Ordering::Relaxed);
        if t.elapsed() > Duration::from_secs(1) {
            eprintln!(
                "sample-{written}: took {:.1} s to make",
                t.elapsed().as_secs_f64()
            );
        }
        if let Some(m) = m {
            std::fs::write(dir.join(format!("sample-{written}")), m).map_err(|e| e.to_string())?;
            written += 1;
            if written == n {
                return Ok(());
            }
        }
    }
    Err(format!(
        "{name}: only {written} of {n} mutants made (no structure-aware mutator?)"
    ))
}

/// FNV-1a of an input, its file name in the corpus.
fn fnv(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// Where inputs are written for the loaders: memory-backed `/dev/shm` where it exists.
fn scratch_dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    }
}

fn main() -> ExitCode {
    install_hook();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("targets") => {
            println!("{}", TARGETS.join("\n"));
            Ok(())
        }
        Some("sample") => match (
            args.get(1),
            args.get(2).and_then(|n| n.parse().ok()),
            args.get(3),
        ) {
            (Some(t), Some(n), Some(dir)) => sample(t, n, Path::new(dir), args.get(4)),
            _ => Err(usage()),
        },
        Some("seeds") => match args.get(1) {
            Some(dir) => seeds::write_all(Path::new(dir)),
            None => Err(usage()),
        },
        Some(cmd @ ("run" | "replay")) => match parse_options(&args[1..]) {
            Ok((o, rest)) => match (cmd, rest.split_first()) {
                ("run", Some((t, []))) => fuzz(t, &o),
                ("replay", Some((t, files))) if !files.is_empty() => replay(t, files, &o),
                _ => Err(usage()),
            },
            Err(e) => Err(format!("{e}\n{}", usage())),
        },
        _ => Err(usage()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
