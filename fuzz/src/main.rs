//! `pemlight-fuzz`: coverage-guided fuzzing of pemlight's loaders on stable Rust, with no
//! tool beyond rustc (`scripts/fuzz.sh` builds it with LLVM's SanitizerCoverage and runs it).
//!
//! ```text
//! pemlight-fuzz run TARGET [--seconds S] [--runs N] [--corpus DIR] [--artifacts DIR]
//!                          [--max-len BYTES] [--budget-mib M] [--hang-ms T] [--seed X]
//! pemlight-fuzz replay TARGET FILE...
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

mod coverage;
mod guard;
mod mutate;
mod seeds;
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
}

fn usage() -> String {
    format!(
        "usage: pemlight-fuzz run TARGET [--seconds S] [--runs N] [--corpus DIR] \
         [--artifacts DIR] [--max-len BYTES] [--budget-mib M] [--hang-ms T] [--seed X]\n       \
         pemlight-fuzz replay TARGET FILE...\n       pemlight-fuzz seeds DIR\n       \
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

/// Runs `input` on `target` under the guards and returns what the loader said; a panic is a
/// finding (saved, exit 71).
fn execute(target: &Target, input: &[u8], artifacts: &Path) -> String {
    guard::begin(input);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target.run(input)));
    guard::end();
    match result {
        Ok(Ok(said)) => said,
        Ok(Err(e)) => {
            eprintln!("pemlight-fuzz: cannot write the input to the scratch folder: {e}");
            std::process::exit(2);
        }
        Err(_) => {
            let path = artifacts.join(format!("crash-{}", target.name()));
            let _ = std::fs::write(&path, input);
            eprintln!(
                "pemlight-fuzz: crash: {} panicked on an input of {} bytes, saved as {}",
                target.name(),
                input.len(),
                path.display()
            );
            std::process::exit(guard::EXIT_CRASH);
        }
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
    let mutator = Mutator::new(&initial, o.max_len);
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
        let input = mutator.mutate(&mut rng, &corpus[pick], other);
        let _ = execute(&target, &input, &o.artifacts);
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
    println!(
        "pemlight-fuzz {name}: {runs} runs in {secs:.0} s ({:.0}/s), corpus {} ({kept_initial} \
         from seeds and earlier runs), {} edges of {}, no findings",
        runs as f64 / secs.max(1e-9),
        corpus.len(),
        virgin.edges,
        coverage::guards()
    );
    Ok(())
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
        let said = execute(&target, &input, &o.artifacts);
        println!("{f}: {said} ({:.1} ms)", t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(())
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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("targets") => {
            println!("{}", TARGETS.join("\n"));
            Ok(())
        }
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
