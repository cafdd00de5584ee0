//! A small on-disk cache for results that are pure functions of their inputs and of the
//! code that computes them, such as the glossiness calibration of a PEM set (paper §3.2, which
//! costs tens of seconds at face 256 and is the same for every render with that face size
//! and filter).
//!
//! An entry is a JSON file named by a hash of `(namespace, key, SOURCE_FINGERPRINT)`, where
//! the fingerprint hashes the PEM and cube-map sources at build time (`build.rs`): editing
//! that code invalidates every entry. The file also stores the full key, which is compared on
//! read, so that a hash collision cannot return a wrong value.
//!
//! Location: `$PEMLIGHT_CACHE_DIR`, else `$XDG_CACHE_HOME/pemlight`, else
//! `$HOME/.cache/pemlight`. `PEMLIGHT_CACHE_DIR=off` disables it. The cache never fails a
//! computation: an unreadable, corrupt or mismatched entry is recomputed (and replaced), an
//! unwritable folder only costs the recomputation next time (both logged at debug level).

use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Hash of the PEM and cube-map sources this crate was built from (`build.rs`).
pub const SOURCE_FINGERPRINT: &str = env!("PEMLIGHT_PEM_SOURCE_HASH");

/// The cache folder from the environment (module docs), or `None` when disabled or no
/// location is known.
pub fn cache_dir() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    if let Some(dir) = var("PEMLIGHT_CACHE_DIR") {
        return (dir != "off").then(|| PathBuf::from(dir));
    }
    if let Some(xdg) = var("XDG_CACHE_HOME") {
        return Some(PathBuf::from(xdg).join("pemlight"));
    }
    var("HOME").map(|h| PathBuf::from(h).join(".cache").join("pemlight"))
}

#[derive(Serialize, Deserialize)]
struct Entry<T> {
    namespace: String,
    key: String,
    fingerprint: String,
    value: T,
}

/// The entry file for `(namespace, key)` in `dir`.
pub fn entry_path(dir: &Path, namespace: &str, key: &str) -> PathBuf {
    // A file name only: the entry stores the full key, which is what is trusted.
    use std::hash::{Hash, Hasher};
    let mut hasher = std::hash::DefaultHasher::new();
    (namespace, key, SOURCE_FINGERPRINT).hash(&mut hasher);
    let h = hasher.finish();
    dir.join(format!("{namespace}-{h:016x}.json"))
}

/// The cached value for `(namespace, key)` in `dir` (or the [`cache_dir`] when `dir` is
/// `None`), or `compute()`'s, which is then stored. `key` must describe every input of
/// `compute` (the code is covered by [`SOURCE_FINGERPRINT`]).
pub fn get_or_compute<T, F>(dir: Option<&Path>, namespace: &str, key: &str, compute: F) -> T
where
    T: Serialize + DeserializeOwned,
    F: FnOnce() -> T,
{
    let owned;
    let dir = match dir {
        Some(d) => d,
        None => match cache_dir() {
            Some(d) => {
                owned = d;
                &owned
            }
            None => return compute(),
        },
    };
    let path = entry_path(dir, namespace, key);
    match std::fs::read(&path) {
        Ok(bytes) => match serde_json::from_slice::<Entry<T>>(&bytes) {
            Ok(e)
                if e.namespace == namespace
                    && e.key == key
                    && e.fingerprint == SOURCE_FINGERPRINT =>
            {
                tracing::debug!(file = %path.display(), "cache hit");
                return e.value;
            }
            Ok(_) => tracing::debug!(file = %path.display(), "cache entry for another key"),
            Err(err) => tracing::debug!(file = %path.display(), %err, "corrupt cache entry"),
        },
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
        Err(err) => tracing::debug!(file = %path.display(), %err, "unreadable cache entry"),
    }
    let value = compute();
    let entry = Entry {
        namespace: namespace.to_string(),
        key: key.to_string(),
        fingerprint: SOURCE_FINGERPRINT.to_string(),
        value,
    };
    if let Err(err) = store(&path, &entry) {
        tracing::debug!(file = %path.display(), %err, "cache entry not written");
    }
    entry.value
}

fn store<T: Serialize>(path: &Path, entry: &Entry<T>) -> std::io::Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let bytes = serde_json::to_vec(entry).map_err(std::io::Error::other)?;
    // Write to a temporary file unique to this process and call, and rename it into place,
    // so that a concurrent reader sees either no entry or a whole one.
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_extension(format!("tmp{}-{n}", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn second_call_reads_the_stored_value_without_computing() {
        let dir = tempfile::tempdir().unwrap();
        let calls = Cell::new(0);
        let f = || {
            calls.set(calls.get() + 1);
            vec![1.5f64, 2.5]
        };
        let a: Vec<f64> = get_or_compute(Some(dir.path()), "t", "k", f);
        let b: Vec<f64> = get_or_compute(Some(dir.path()), "t", "k", f);
        assert_eq!((a, b, calls.get()), (vec![1.5, 2.5], vec![1.5, 2.5], 1));
        // Another key computes again.
        let c: Vec<f64> = get_or_compute(Some(dir.path()), "t", "k2", || vec![9.0]);
        assert_eq!(c, vec![9.0]);
    }

    #[test]
    fn corrupt_or_mismatched_entries_are_recomputed_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let path = entry_path(dir.path(), "t", "k");
        std::fs::write(&path, b"{ not json").unwrap();
        let v: u32 = get_or_compute(Some(dir.path()), "t", "k", || 7);
        assert_eq!(v, 7);
        let again: u32 = get_or_compute(Some(dir.path()), "t", "k", || 8);
        assert_eq!(
            again, 7,
            "the corrupt entry was replaced by the computed one"
        );
        // An entry that names another key (a hash collision) is not trusted.
        let forged = Entry {
            namespace: "t".to_string(),
            key: "other".to_string(),
            fingerprint: SOURCE_FINGERPRINT.to_string(),
            value: 1u32,
        };
        std::fs::write(&path, serde_json::to_vec(&forged).unwrap()).unwrap();
        let v: u32 = get_or_compute(Some(dir.path()), "t", "k", || 7);
        assert_eq!(v, 7);
        // A value of another type is corrupt for this reader.
        std::fs::write(
            &path,
            br#"{"namespace":"t","key":"k","fingerprint":"x","value":"s"}"#,
        )
        .unwrap();
        let v: u32 = get_or_compute(Some(dir.path()), "t", "k", || 5);
        assert_eq!(v, 5);
    }

    #[test]
    fn an_unwritable_folder_still_computes() {
        let dir = tempfile::tempdir().unwrap();
        // A file where the folder should be: create_dir_all fails.
        let blocked = dir.path().join("file");
        std::fs::write(&blocked, b"x").unwrap();
        let v: u32 = get_or_compute(Some(&blocked.join("sub")), "t", "k", || 3);
        assert_eq!(v, 3);
    }

    #[test]
    fn fingerprint_is_a_hex_hash() {
        assert_eq!(SOURCE_FINGERPRINT.len(), 16);
        assert!(SOURCE_FINGERPRINT.chars().all(|c| c.is_ascii_hexdigit()));
    }
}
