//! Fingerprints the PEM and cube-map sources, so that results cached on disk from them (the
//! glossiness calibration, `pemlight_core::cache`) are recomputed whenever that code changes.

use std::path::Path;

fn main() {
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir("src/pem")
        .expect("src/pem is part of the crate")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .collect();
    files.push(Path::new("src/cube.rs").to_path_buf());
    files.sort();
    // The fingerprint is a cache key, not a security measure: any stable hash will do.
    use std::hash::{Hash, Hasher};
    let mut hasher = std::hash::DefaultHasher::new();
    for f in &files {
        f.to_string_lossy().hash(&mut hasher);
        std::fs::read(f).expect("readable source").hash(&mut hasher);
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let hash = hasher.finish();
    println!("cargo:rerun-if-changed=src/pem");
    println!("cargo:rustc-env=PEMLIGHT_PEM_SOURCE_HASH={hash:016x}");
}
