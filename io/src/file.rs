//! Files named from outside (the command line, a parameter, a bag's `metadata.yaml`, a play
//! request) are opened here: regular files only, and read whole only up to a size cap.
//!
//! A FIFO would block the reader forever, a device (`/dev/zero`, also behind a symlink) never
//! ends, and a huge file fills memory before anything could check it; each is refused with
//! the file, what it is, and the bound. The type is checked on the path (`stat`, following
//! symlinks) before opening, so that opening a FIFO never blocks, and again on the opened file.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest parameter or configuration file read (YAML, JSON text): 16 MiB.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// Largest storage file of a bag read whole: 4 GiB.
pub const MAX_BAG_FILE_BYTES: u64 = 4 << 30;

/// Why a file named from outside was not read.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// It cannot be opened or read.
    #[error("cannot open {path}: {why}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The reason.
        why: std::io::Error,
    },
    /// It is a folder, FIFO, socket or device.
    #[error("{path} is {kind}, not a regular file")]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
    },
    /// It is larger than the cap.
    #[error("{path} is {bytes} bytes: it must be at most {limit} bytes")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (or what was read before the cap).
        bytes: u64,
        /// The cap.
        limit: u64,
    },
    /// It is not UTF-8 text.
    #[error("{path} is not UTF-8 text")]
    NotText {
        /// The file.
        path: PathBuf,
    },
}

fn kind_of(t: std::fs::FileType) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a folder")
    } else if t.is_fifo() {
        Some("a FIFO (named pipe)")
    } else if t.is_socket() {
        Some("a socket")
    } else if t.is_char_device() || t.is_block_device() {
        Some("a device")
    } else {
        Some("not a file")
    }
}

/// Opens the regular file at `path` (symlinks followed) and returns it with its size in bytes.
pub fn open_regular(path: &Path) -> Result<(std::fs::File, u64), FileError> {
    let io = |why| FileError::Io { path: path.to_path_buf(), why };
    let not_regular = |kind| FileError::NotRegular { path: path.to_path_buf(), kind };
    if let Some(kind) = kind_of(std::fs::metadata(path).map_err(io)?.file_type()) {
        return Err(not_regular(kind));
    }
    let f = std::fs::File::open(path).map_err(io)?;
    let meta = f.metadata().map_err(io)?;
    if let Some(kind) = kind_of(meta.file_type()) {
        return Err(not_regular(kind));
    }
    Ok((f, meta.len()))
}

/// Checks that `path` is a regular file (for readers that open it themselves).
pub fn check_regular(path: &Path) -> Result<(), FileError> {
    open_regular(path).map(|_| ())
}

/// The bytes of the regular file at `path`, at most `limit` of them.
pub fn read_capped(path: &Path, limit: u64) -> Result<Vec<u8>, FileError> {
    let (f, len) = open_regular(path)?;
    let too_large = |bytes| FileError::TooLarge { path: path.to_path_buf(), bytes, limit };
    if len > limit {
        return Err(too_large(len));
    }
    // The size may change under us: read one byte past the cap to see.
    let mut out = Vec::with_capacity(len as usize);
    f.take(limit + 1).read_to_end(&mut out).map_err(|why| FileError::Io { path: path.to_path_buf(), why })?;
    if out.len() as u64 > limit {
        return Err(too_large(out.len() as u64));
    }
    Ok(out)
}

/// The text of the regular file at `path`, at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> Result<String, FileError> {
    String::from_utf8(read_capped(path, MAX_TEXT_BYTES)?).map_err(|_| FileError::NotText { path: path.to_path_buf() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("corti-io-file-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn regular_files_are_read_and_others_named() {
        let d = scratch("kinds");
        std::fs::write(d.join("a.yaml"), "x: 1\n").unwrap();
        assert_eq!(read_text(&d.join("a.yaml")).unwrap(), "x: 1\n");
        let fifo = d.join("pipe");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        // Refused at once, without blocking on the FIFO.
        for (path, kind) in [(fifo.clone(), "FIFO"), (PathBuf::from("/dev/zero"), "device"), (d.clone(), "folder")] {
            let e = read_text(&path).unwrap_err().to_string();
            assert!(e.contains(kind) && e.contains(&path.display().to_string()), "{e}");
        }
        std::os::unix::fs::symlink("/dev/zero", d.join("zero.yaml")).unwrap();
        assert!(matches!(read_text(&d.join("zero.yaml")), Err(FileError::NotRegular { .. })));
        assert!(matches!(read_text(&d.join("absent")), Err(FileError::Io { .. })));
        std::fs::write(d.join("bin"), [0xFFu8, 0xFE, 0x00]).unwrap();
        assert!(matches!(read_text(&d.join("bin")), Err(FileError::NotText { .. })));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_file_over_the_cap_is_refused_before_it_is_read() {
        let d = scratch("cap");
        let big = d.join("big.yaml");
        // Sparse: the size is there, the bytes are not.
        std::fs::File::create(&big).unwrap().set_len(MAX_TEXT_BYTES + 1).unwrap();
        let e = read_text(&big).unwrap_err();
        assert!(
            matches!(e, FileError::TooLarge { bytes, limit, .. } if bytes == MAX_TEXT_BYTES + 1 && limit == MAX_TEXT_BYTES)
        );
        assert!(e.to_string().contains(&format!("at most {MAX_TEXT_BYTES} bytes")), "{e}");
        assert!(read_capped(&big, 100).unwrap_err().to_string().contains("at most 100 bytes"));
        let _ = std::fs::remove_dir_all(&d);
    }
}
