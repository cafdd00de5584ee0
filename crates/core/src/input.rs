//! Reading untrusted input files within a budget: every loader reads its file (and every file
//! that file refers to) through [`read_bounded`], which refuses anything that is not a regular
//! file (a device such as `/dev/zero`, a pipe, a folder) and any file larger than the budget
//! *before* reading it, so that no declared or actual size can make a loader allocate without
//! bound. [`confined`] resolves a reference made by one file (a glTF buffer or image URI) and
//! refuses it when it leaves the referencing file's folder.

use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// Largest input file read into memory, in bytes (1 GiB): far above every real mesh or
/// environment map we read (the Stanford dragon PLY is 1.7 MiB, a 4k EXR about 100 MiB), and
/// small enough that reading the file cannot exhaust memory on its own.
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Not a regular file: a device, pipe, socket or folder.
    #[error("{}: not a regular file (a device, pipe or folder); refused", path.display())]
    NotAFile { path: PathBuf },
    /// Larger than the budget.
    #[error("{}: {size} bytes is more than the {max} bytes an input file may have", path.display())]
    TooLarge { path: PathBuf, size: u64, max: u64 },
    /// Opening or reading failed.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl InputError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            InputError::NotAFile { path }
            | InputError::TooLarge { path, .. }
            | InputError::Io { path, .. } => path,
        }
    }
}

/// The whole of the regular file `path`, refused before reading when it is not a regular file
/// or holds more than `max` bytes (also when it grows past `max` while being read).
pub fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let not_a_file = || InputError::NotAFile {
        path: path.to_path_buf(),
    };
    // Looked at before opening: opening a FIFO would block until a writer comes.
    if !std::fs::metadata(path).map_err(io)?.is_file() {
        return Err(not_a_file());
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(not_a_file());
    }
    let too_large = |size| InputError::TooLarge {
        path: path.to_path_buf(),
        size,
        max,
    };
    if meta.len() > max {
        return Err(too_large(meta.len()));
    }
    // The length is only a hint (the file may change): read at most one byte past the budget.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Largest ratio of decoded to compressed bytes of deflate (RFC 1951: a 258-byte match in
/// about 2 bits), the bound of [`check_png_size`].
pub const DEFLATE_MAX_RATIO: usize = 1032;

/// Checks a PNG's declared `width × height` against its `bytes` before any pixel storage is
/// allocated: its rows are at least `1 + ⌈width · channels · depth / 8⌉` bytes each (a filter
/// byte and the samples; channels and bit depth from the IHDR chunk when it is where the
/// PNG specification puts it, else 1-bit grey) after inflating, which deflate shrinks by at
/// most [`DEFLATE_MAX_RATIO`]. (Interlacing only adds bytes.) Also checks every `PLTE`
/// chunk ([`check_png_palette`]). `O(chunks)`.
pub fn check_png_size(width: usize, height: usize, bytes: &[u8]) -> Result<(), String> {
    check_png_palette(bytes)?;
    let bits_per_pixel = match bytes.get(12..26) {
        Some([b'I', b'H', b'D', b'R', .., depth, colour]) => {
            let channels = match colour {
                2 => 3,
                4 => 2,
                6 => 4,
                _ => 1,
            };
            channels * (*depth).max(1) as usize
        }
        _ => 1,
    };
    let row = 1 + width.saturating_mul(bits_per_pixel).div_ceil(8);
    let raw = height.saturating_mul(row);
    let len = bytes.len();
    if raw / DEFLATE_MAX_RATIO > len {
        return Err(format!(
            "the header declares {width}x{height} pixels, at least {raw} bytes of rows, which \
             {len} bytes cannot hold even at deflate's largest ratio"
        ));
    }
    Ok(())
}

/// Checks that every `PLTE` chunk of a PNG holds 1 to 256 entries of 3 bytes (its length a
/// multiple of 3, at most 768), as the PNG specification requires: the `png` crate's palette
/// expansion indexes past its slice on any other length (a panic, found by the fuzzer). Walks
/// the chunk list once, by the lengths it declares, up to `IDAT` or the end of the bytes.
pub fn check_png_palette(bytes: &[u8]) -> Result<(), String> {
    let mut at = 8usize;
    while let Some(head) = bytes.get(at..at.saturating_add(8)) {
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        match &head[4..8] {
            b"PLTE" if len == 0 || !len.is_multiple_of(3) || len > 768 => {
                return Err(format!(
                    "the PLTE chunk is {len} bytes, not 1 to 256 entries of 3 bytes"
                ));
            }
            // The palette precedes the image data: nothing after it needs walking.
            b"IDAT" | b"IEND" => break,
            _ => {}
        }
        at = at.saturating_add(12).saturating_add(len);
    }
    Ok(())
}

/// Why a reference from one file to another was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfineError {
    /// An absolute path (or `file:` URI with one).
    #[error("'{reference}' is an absolute path; only files in {} may be read", dir.display())]
    Absolute { reference: String, dir: PathBuf },
    /// A relative path that leaves the folder (`..`), directly or through a link.
    #[error("'{reference}' leads outside {}; only files in that folder may be read", dir.display())]
    Escapes { reference: String, dir: PathBuf },
}

/// Canonical paths of the files named on the command line ([`allow_named`]).
static NAMED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Lets references made by other files ([`confined`]) reach `path`, a file the user named on
/// the command line, wherever it lies. Its canonical path is recorded; a path that does not
/// exist is ignored (nothing can refer to it then).
pub fn allow_named(path: &Path) {
    if let (Ok(real), Ok(mut named)) = (path.canonicalize(), NAMED.lock()) {
        if !named.contains(&real) {
            named.push(real);
        }
    }
}

/// Whether `path` is a file named on the command line ([`allow_named`]).
fn is_named(path: &Path) -> bool {
    match (path.canonicalize(), NAMED.lock()) {
        (Ok(real), Ok(named)) => named.contains(&real),
        _ => false,
    }
}

/// The file that `reference` (a relative path, already percent-decoded) names inside `dir`,
/// refused when it is absolute or leaves `dir`: by `..` components, or through a symbolic
/// link (checked on the canonical paths when the file exists; a file that does not exist is
/// returned as joined, for the caller's "does not exist" error). A file named on the command
/// line ([`allow_named`]) may be referred to from anywhere.
pub fn confined(dir: &Path, reference: &str) -> Result<PathBuf, ConfineError> {
    let joined = dir.join(reference);
    match confined_strictly(dir, reference) {
        Err(_) if is_named(&joined) => Ok(joined),
        result => result,
    }
}

/// [`confined`] without the files named on the command line.
fn confined_strictly(dir: &Path, reference: &str) -> Result<PathBuf, ConfineError> {
    let rel = Path::new(reference);
    let absolute = || ConfineError::Absolute {
        reference: reference.to_string(),
        dir: dir.to_path_buf(),
    };
    let escapes = || ConfineError::Escapes {
        reference: reference.to_string(),
        dir: dir.to_path_buf(),
    };
    if rel.is_absolute() || rel.has_root() {
        return Err(absolute());
    }
    let mut depth = 0i64;
    for c in rel.components() {
        match c {
            Component::Normal(_) => depth += 1,
            Component::CurDir => {}
            Component::ParentDir => {
                depth -= 1;
                if depth < 0 {
                    return Err(escapes());
                }
            }
            Component::RootDir | Component::Prefix(_) => return Err(absolute()),
        }
    }
    let joined = dir.join(rel);
    if let (Ok(real_dir), Ok(real)) = (dir.canonicalize(), joined.canonicalize()) {
        if !real.starts_with(&real_dir) {
            return Err(escapes());
        }
    }
    Ok(joined)
}

/// An 8-bit RGB PNG whose header declares `width × height` but whose image data is an empty
/// zlib stream (70 bytes in all), for tests of the size checks.
#[cfg(test)]
pub(crate) fn png_declaring(width: u32, height: u32) -> Vec<u8> {
    // CRC-32 of PNG chunks (ISO 3309, polynomial 0xEDB88320).
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    chunk(b"IEND", &[]);
    png
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_folders_are_refused_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            read_bounded(dir.path(), MAX_INPUT_BYTES),
            Err(InputError::NotAFile { .. })
        ));
        #[cfg(unix)]
        assert!(matches!(
            read_bounded(Path::new("/dev/zero"), MAX_INPUT_BYTES),
            Err(InputError::NotAFile { .. })
        ));
    }

    #[test]
    fn png_rows_are_bounded_by_the_bytes_present() {
        // 8-bit RGB (IHDR depth 8, colour 2): 16384 rows of 1 + 3·4096 bytes, 201 MB, need
        // at least 195 KB of deflate; a 1-bit-grey reading would have let 8 KB pass.
        let png = png_declaring(4096, 16384);
        let mut padded = png.clone();
        padded.resize(100_000, 0);
        assert!(check_png_size(4096, 16384, &padded).is_err());
        padded.resize(200_000, 0);
        assert!(check_png_size(4096, 16384, &padded).is_ok());
        assert!(check_png_size(2, 1, &png_declaring(2, 1)).is_ok());
    }

    #[test]
    fn png_palettes_must_hold_whole_entries() {
        let with_plte = |len: usize| {
            // After the IHDR chunk (8 + 25 bytes), before IDAT, as the specification
            // places it (the CRC is left zero: it is not what is checked).
            let png = png_declaring(2, 1);
            let mut plte = (len as u32).to_be_bytes().to_vec();
            plte.extend_from_slice(b"PLTE");
            plte.resize(12 + len, 0);
            [&png[..33], &plte, &png[33..]].concat()
        };
        for ok in [3, 6, 768] {
            assert!(check_png_palette(&with_plte(ok)).is_ok(), "{ok}");
        }
        for bad in [0, 1, 2, 4, 771] {
            let e = check_png_size(2, 1, &with_plte(bad)).unwrap_err();
            assert!(e.contains("PLTE"), "{bad}: {e}");
        }
    }

    #[test]
    fn files_over_the_budget_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.bin");
        std::fs::write(&path, [7u8; 10]).unwrap();
        assert_eq!(read_bounded(&path, 10).unwrap(), vec![7u8; 10]);
        match read_bounded(&path, 9) {
            Err(InputError::TooLarge {
                size: 10, max: 9, ..
            }) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn references_stay_in_their_folder() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("sub/a.bin"), b"x").unwrap();
        let d = dir.path();
        assert_eq!(confined(d, "sub/a.bin").unwrap(), d.join("sub/a.bin"));
        assert_eq!(
            confined(d, "sub/../sub/a.bin").unwrap(),
            d.join("sub/../sub/a.bin")
        );
        assert!(matches!(
            confined(d, "../a.bin"),
            Err(ConfineError::Escapes { .. })
        ));
        assert!(matches!(
            confined(d, "sub/../../a.bin"),
            Err(ConfineError::Escapes { .. })
        ));
        assert!(matches!(
            confined(d, "/etc/passwd"),
            Err(ConfineError::Absolute { .. })
        ));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("/dev/zero", d.join("zero.bin")).unwrap();
            assert!(matches!(
                confined(d, "zero.bin"),
                Err(ConfineError::Escapes { .. })
            ));
        }
    }

    #[test]
    fn files_named_on_the_command_line_may_be_referred_to_from_anywhere() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        let named = dir.path().join("named.bin");
        let other = dir.path().join("other.bin");
        std::fs::write(&named, b"x").unwrap();
        std::fs::write(&other, b"x").unwrap();
        let sub = dir.path().join("sub");
        assert!(confined(&sub, "../named.bin").is_err());
        allow_named(&named);
        assert_eq!(
            confined(&sub, "../named.bin").unwrap(),
            sub.join("../named.bin")
        );
        let absolute = named.to_string_lossy().into_owned();
        assert_eq!(confined(&sub, &absolute).unwrap(), named);
        assert!(
            confined(&sub, "../other.bin").is_err(),
            "only the named file"
        );
    }
}
