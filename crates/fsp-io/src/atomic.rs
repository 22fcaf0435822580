//! Writing files so that a failure leaves nothing half-written.

use std::path::Path;

use crate::track_file::OutputError;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename. On
/// failure no file is left behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    fsp_core::atomic::write_atomic(path, bytes).map_err(|source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Checks that a file can be created at `path` (its folder exists and is writable) before long
/// work starts; leaves nothing behind.
pub fn check_writable(path: &Path) -> Result<(), OutputError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let err = |source: std::io::Error| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "it is a folder, not a file",
        )));
    }
    if !dir.is_dir() {
        // Name the part of the path that is wrong rather than the probe file's name.
        let existing = dir
            .ancestors()
            .find(|a| !a.as_os_str().is_empty() && a.exists());
        let message = match existing {
            Some(a) if !a.is_dir() => format!("{} is a file, not a folder", a.display()),
            _ => format!("the folder {} does not exist", dir.display()),
        };
        return Err(err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            message,
        )));
    }
    tempfile::NamedTempFile::new_in(dir).map_err(|e| {
        // tempfile appends the random name of its probe file; leave it out.
        let text = e.to_string();
        let text = text.split(" at path ").next().unwrap_or(&text).to_string();
        err(std::io::Error::new(e.kind(), text))
    })?;
    Ok(())
}
