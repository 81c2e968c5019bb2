//! Atomic writes: a file appears whole or not at all, and survives a crash once written.

use std::io::Write as _;
use std::path::Path;

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically: a named temporary file in the same folder, fsync,
/// rename over `path` (tempfile's persist), then fsync of the folder so that the rename is
/// durable too.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = temp_builder(".vbisweep-", ".tmp")
        .tempfile_in(dir)
        .map_err(|e| Error::io(dir, e))?;
    // Errors name the file being written, not its temporary (which is removed on drop).
    tmp.write_all(bytes).map_err(|e| Error::io(path, e))?;
    tmp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    sync_dir(dir);
    Ok(())
}

/// A temporary-file builder for outputs: `prefix…suffix` in the target folder, readable by
/// everyone the folder lets in (tempfile's default is owner-only; the umask still applies).
pub fn temp_builder<'a>(prefix: &'a str, suffix: &'a str) -> tempfile::Builder<'a, 'a> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix).suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o644));
    }
    b
}

/// Makes a rename in `dir` durable; not every file system supports fsync on folders.
pub fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}
