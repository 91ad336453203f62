//! Atomic replacement of files: write to a temporary name in the same
//! directory, flush it to disk, rename it over the final name, then sync the
//! directory. A process killed at any moment (SIGKILL included) leaves the
//! old file or the new one under the final name, never a mixture; at worst a
//! stray `<name>.tmp<pid>` remains, which is safe to delete.

use std::path::{Path, PathBuf};

/// The temporary name used while `path` is written: `<name>.tmp<pid>`.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    path.with_file_name(format!("{name}.tmp{}", std::process::id()))
}

/// Write `path` atomically: `write` fills the temporary file it is given,
/// which is then synced and renamed. On any failure the temporary file is
/// removed and `path` is untouched; `io` turns an I/O error on a named file
/// into the caller's error type.
pub fn replace_with<E>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
    io: impl Fn(&Path, std::io::Error) -> E,
) -> Result<(), E> {
    let tmp = temporary_path(path);
    let result = write(&tmp).and_then(|()| {
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| io(path, e))?;
        // Make the rename itself durable (best effort: not every
        // filesystem lets a directory be opened for syncing).
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::File::open(dir).and_then(|d| d.sync_all());
        }
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Write `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    replace_with(
        path,
        |tmp| std::fs::write(tmp, bytes),
        |p, e| std::io::Error::new(e.kind(), format!("{}: {e}", p.display())),
    )
}
