//! Fingerprints the PEM and cube-map sources, so that results cached on disk from them (the
//! glossiness calibration, `pemlight_core::cache`) are recomputed whenever that code changes.

use std::path::Path;

/// FNV-1a, 64 bit: a stable hash with no dependency (the fingerprint is a cache key, not a
/// security measure).
fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

fn main() {
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir("src/pem")
        .expect("src/pem is part of the crate")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .collect();
    files.push(Path::new("src/cube.rs").to_path_buf());
    files.sort();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for f in &files {
        fnv1a(&mut hash, f.to_string_lossy().as_bytes());
        fnv1a(&mut hash, &std::fs::read(f).expect("readable source"));
        println!("cargo:rerun-if-changed={}", f.display());
    }
    println!("cargo:rerun-if-changed=src/pem");
    println!("cargo:rustc-env=PEMLIGHT_PEM_SOURCE_HASH={hash:016x}");
}
