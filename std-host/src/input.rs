//! Bounded reads of every input file (scene files, OBJ and MTL meshes, EXR references).
//!
//! A path that is not a regular file (`/dev/zero`, a FIFO, a directory) is refused before
//! anything is read, and a regular file larger than the limit of its kind is refused from
//! its size; the read itself also stops one byte past the limit, so a file that grows while
//! it is read cannot exhaust memory either. Errors ([`InputError`]) name the file, its size
//! and the limit.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The largest scene file (TOML) read: 64 MiB.
pub const MAX_SCENE_FILE_BYTES: u64 = 64 << 20;

/// The largest mesh file (OBJ, MTL) read: 2 GiB (about 40 M triangles of text).
pub const MAX_MESH_FILE_BYTES: u64 = 2 << 30;

/// The largest EXR file read: 1 GiB (the pixel limit of `image_io::MAX_EXR_PIXELS` in
/// uncompressed RGBA float is 1 GiB).
pub const MAX_EXR_FILE_BYTES: u64 = 1 << 30;

/// Why [`read_bounded`] or [`read_text_bounded`] refused a file. Every variant carries
/// `what` (the kind of file, as the caller named it: `scene file`, `OBJ`, …) and the path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// Its metadata or its bytes could not be read.
    #[error("{what} {}: cannot read it ({source})", path.display())]
    Unreadable {
        /// The kind of file.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// What the system reported.
        #[source]
        source: std::io::Error,
    },
    /// Not a regular file (a device, pipe or directory).
    #[error(
        "{what} {}: not a regular file (a device, pipe or directory cannot be read)",
        path.display()
    )]
    NotAFile {
        /// The kind of file.
        what: &'static str,
        /// The path.
        path: PathBuf,
    },
    /// Larger than the limit of its kind.
    #[error("{what} {}: {size} bytes, more than the limit of {limit} bytes", path.display())]
    TooLarge {
        /// The kind of file.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Its size in bytes.
        size: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// It could not be opened.
    #[error("{what} {}: cannot open it ({source})", path.display())]
    Unopenable {
        /// The kind of file.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// What the system reported.
        #[source]
        source: std::io::Error,
    },
    /// It grew past the limit while it was read.
    #[error(
        "{what} {}: grew past the limit of {limit} bytes while being read",
        path.display()
    )]
    Grew {
        /// The kind of file.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The limit in bytes.
        limit: u64,
    },
    /// Text that is not UTF-8.
    #[error("{what} {}: not UTF-8 text (at byte {})", path.display(), source.valid_up_to())]
    NotUtf8 {
        /// The kind of file.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Where the text stops being UTF-8.
        #[source]
        source: std::str::Utf8Error,
    },
}

impl InputError {
    /// The file it is about.
    pub fn path(&self) -> &Path {
        match self {
            Self::Unreadable { path, .. }
            | Self::NotAFile { path, .. }
            | Self::TooLarge { path, .. }
            | Self::Unopenable { path, .. }
            | Self::Grew { path, .. }
            | Self::NotUtf8 { path, .. } => path,
        }
    }
}

/// Reads `path` whole if it is a regular file of at most `limit` bytes.
///
/// # Errors
/// An [`InputError`] naming `what` and the file: missing, not a regular file, larger than
/// `limit` (with both sizes), or unreadable.
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, InputError> {
    let unreadable = |source| InputError::Unreadable {
        what,
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(unreadable)?;
    if !meta.is_file() {
        return Err(InputError::NotAFile {
            what,
            path: path.to_path_buf(),
        });
    }
    if meta.len() > limit {
        return Err(InputError::TooLarge {
            what,
            path: path.to_path_buf(),
            size: meta.len(),
            limit,
        });
    }
    let file = std::fs::File::open(path).map_err(|source| InputError::Unopenable {
        what,
        path: path.to_path_buf(),
        source,
    })?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(unreadable)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::Grew {
            what,
            path: path.to_path_buf(),
            limit,
        });
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text.
///
/// # Errors
/// As [`read_bounded`], or text that is not UTF-8 ([`InputError::NotUtf8`], with the byte
/// offset).
pub fn read_text_bounded(
    path: &Path,
    limit: u64,
    what: &'static str,
) -> Result<String, InputError> {
    let bytes = read_bounded(path, limit, what)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        what,
        path: path.to_path_buf(),
        source: e.utf8_error(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_large_files_are_refused() {
        #[cfg(unix)]
        {
            let e = read_bounded(Path::new("/dev/zero"), 10, "--scene")
                .unwrap_err()
                .to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.toml");
        std::fs::write(&p, vec![b'a'; 100]).unwrap();
        let e = read_bounded(&p, 99, "scene").unwrap_err().to_string();
        assert!(e.contains("100 bytes") && e.contains("99"), "{e}");
        assert_eq!(read_bounded(&p, 100, "scene").unwrap().len(), 100);
        let e = read_bounded(dir.path(), 100, "scene")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}
