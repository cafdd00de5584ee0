//! What turns a bad run into a finding: a counting allocator with a budget per run, a
//! watchdog for hangs, and signal handlers for aborts and crashes. Each saves the input being
//! run to the artifact file of its kind and exits with that kind's status, using only system
//! calls (no allocation: the allocator or the heap may be what failed).

use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::CString;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Exit status of a panic or a signal (abort, segmentation fault).
pub const EXIT_CRASH: i32 = 71;
/// Exit status of a run over the time limit.
pub const EXIT_HANG: i32 = 72;
/// Exit status of a run over the allocation budget.
pub const EXIT_ALLOC: i32 = 73;

/// Bytes allocated and not yet freed, process-wide.
static LIVE: AtomicUsize = AtomicUsize::new(0);
/// [`LIVE`] when the current run started.
static BASE: AtomicUsize = AtomicUsize::new(0);
/// Whether a run is in progress (the budget and the watchdog apply only then).
static RUNNING: AtomicBool = AtomicBool::new(false);
/// Bytes a run may hold beyond what was live when it started.
static BUDGET: AtomicUsize = AtomicUsize::new(usize::MAX);
/// When the current run started, ms since [`EPOCH`].
static STARTED_MS: AtomicU64 = AtomicU64::new(0);
/// Whether the guarded work is the harness's own (a mutator or a header probe), which gets
/// [`HARNESS_FACTOR`] times the time limit: generating a file of a megapixel in the
/// instrumented build takes a good part of a second, and only a loop that never ends should
/// be reported there.
static HARNESS: AtomicBool = AtomicBool::new(false);

/// How many time limits the harness's own work may take.
const HARNESS_FACTOR: u64 = 10;
/// The input being run.
static INPUT_PTR: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
static INPUT_LEN: AtomicUsize = AtomicUsize::new(0);
/// Artifact paths, made once before the first run.
static ARTIFACTS: OnceLock<Artifacts> = OnceLock::new();
static EPOCH: OnceLock<Instant> = OnceLock::new();

struct Artifacts {
    crash: CString,
    hang: CString,
    alloc: CString,
}

/// The allocator of the fuzz binary: the system's, counting live bytes, refusing (and
/// reporting) an allocation that takes a run over its budget.
pub struct CountingAlloc;

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !admit(layout.size()) {
            over_budget(layout.size());
        }
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !admit(layout.size()) {
            over_budget(layout.size());
        }
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            LIVE.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old && !admit(new_size - old) {
            over_budget(new_size);
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_add(new_size, Ordering::Relaxed);
            LIVE.fetch_sub(old, Ordering::Relaxed);
        }
        p
    }
}

/// Whether `more` bytes keep the current run within its budget.
fn admit(more: usize) -> bool {
    if !RUNNING.load(Ordering::Relaxed) {
        return true;
    }
    let held = LIVE
        .load(Ordering::Relaxed)
        .saturating_sub(BASE.load(Ordering::Relaxed));
    held.saturating_add(more) <= BUDGET.load(Ordering::Relaxed)
}

fn over_budget(size: usize) -> ! {
    let mut msg =
        *b"pemlight-fuzz: allocation over the budget: a request of                      bytes\n";
    write_decimal(&mut msg[56..76], size);
    finding(&msg, |a| &a.alloc, EXIT_ALLOC)
}

/// Writes `n` right-aligned into `buf` (spaces before).
fn write_decimal(buf: &mut [u8], mut n: usize) {
    for b in buf.iter_mut().rev() {
        *b = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
}

/// Prints `msg`, saves the current input to the chosen artifact and exits with `code`,
/// with system calls only.
fn finding(msg: &[u8], which: fn(&Artifacts) -> &CString, code: i32) -> ! {
    unsafe {
        libc::write(2, msg.as_ptr().cast(), msg.len());
        if let Some(a) = ARTIFACTS.get() {
            let path = which(a);
            let fd = libc::open(
                path.as_ptr(),
                libc::O_CREAT | libc::O_WRONLY | libc::O_TRUNC,
                0o644,
            );
            if fd >= 0 {
                let (p, n) = (
                    INPUT_PTR.load(Ordering::Relaxed),
                    INPUT_LEN.load(Ordering::Relaxed),
                );
                if !p.is_null() {
                    libc::write(fd, p.cast(), n);
                }
                libc::close(fd);
                let note = b"pemlight-fuzz: the input is saved as ";
                libc::write(2, note.as_ptr().cast(), note.len());
                let bytes = path.as_bytes();
                libc::write(2, bytes.as_ptr().cast(), bytes.len());
                libc::write(2, b"\n".as_ptr().cast(), 1);
            }
        }
        libc::_exit(code)
    }
}

extern "C" fn on_signal(sig: libc::c_int) {
    let mut msg = *b"pemlight-fuzz: crash: signal     \n";
    write_decimal(&mut msg[29..33], sig as usize);
    finding(&msg, |a| &a.crash, EXIT_CRASH)
}

/// Sets the budget, the artifact paths (`DIR/crash-TARGET`, `hang-TARGET`,
/// `alloc-TARGET`), the signal handlers and the watchdog with its time limit.
pub fn install(artifacts: &std::path::Path, target: &str, budget: usize, hang: Duration) {
    let path = |kind: &str| {
        let p = artifacts.join(format!("{kind}-{target}"));
        CString::new(p.to_string_lossy().into_owned()).expect("artifact path without NUL")
    };
    let _ = ARTIFACTS.set(Artifacts {
        crash: path("crash"),
        hang: path("hang"),
        alloc: path("alloc"),
    });
    let _ = EPOCH.set(Instant::now());
    BUDGET.store(budget, Ordering::Relaxed);
    for sig in [
        libc::SIGABRT,
        libc::SIGSEGV,
        libc::SIGBUS,
        libc::SIGFPE,
        libc::SIGILL,
    ] {
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
            action.sa_flags = libc::SA_ONSTACK;
            libc::sigemptyset(&mut action.sa_mask);
            // Rust's own SIGSEGV handler reports stack overflows and then aborts; keep it for
            // SIGSEGV (its abort arrives here as SIGABRT).
            if sig == libc::SIGSEGV {
                let mut old: libc::sigaction = std::mem::zeroed();
                libc::sigaction(sig, std::ptr::null(), &mut old);
                if old.sa_sigaction != libc::SIG_DFL {
                    continue;
                }
            }
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
    let limit_ms = hang.as_millis() as u64;
    std::thread::Builder::new()
        .name("watchdog".into())
        .spawn(move || loop {
            std::thread::sleep(Duration::from_millis(20));
            if RUNNING.load(Ordering::Relaxed) {
                let started = STARTED_MS.load(Ordering::Relaxed);
                let harness = HARNESS.load(Ordering::Relaxed);
                let limit = if harness {
                    limit_ms * HARNESS_FACTOR
                } else {
                    limit_ms
                };
                if now_ms().saturating_sub(started) > limit {
                    let msg: &[u8] = if harness {
                        b"pemlight-fuzz: hang: the harness (a mutator or a header probe) took \
                          ten times the time limit on the saved input\n"
                    } else {
                        b"pemlight-fuzz: hang: a run took longer than the time limit\n"
                    };
                    finding(msg, |a| &a.hang, EXIT_HANG);
                }
            }
        })
        .expect("watchdog thread");
}

fn now_ms() -> u64 {
    EPOCH.get().map_or(0, |e| e.elapsed().as_millis() as u64)
}

/// Marks the start of the harness's own work on `input` (mutating it, probing its header):
/// the budget applies, and ten times the time limit.
pub fn begin_harness(input: &[u8]) {
    begin(input);
    HARNESS.store(true, Ordering::SeqCst);
}

/// Marks the start of a run of `input` (its memory must stay valid until [`end`]).
pub fn begin(input: &[u8]) {
    HARNESS.store(false, Ordering::SeqCst);
    INPUT_PTR.store(input.as_ptr().cast_mut(), Ordering::Relaxed);
    INPUT_LEN.store(input.len(), Ordering::Relaxed);
    BASE.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
    STARTED_MS.store(now_ms(), Ordering::Relaxed);
    RUNNING.store(true, Ordering::SeqCst);
}

/// Marks the end of the run.
pub fn end() {
    RUNNING.store(false, Ordering::SeqCst);
}

/// Bytes live now (for the report).
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}
