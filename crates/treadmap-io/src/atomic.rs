//! Every output is written to a temporary file beside its target and renamed into place when
//! complete, so a failed command leaves no partial file and never a half-overwritten one.

use crate::error::{WriteError, WriteErrorKind};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Buffer for output files: large enough that a multi-million-vertex PLY is written in few
/// system calls.
const WRITE_BUFFER_BYTES: usize = 1 << 20;

/// Writes `path` through `write`, atomically: either the whole new file is there afterwards,
/// or the old state (no file, or the previous file) is untouched.
pub fn write_atomically<F>(path: &Path, write: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut BufWriter<&mut File>) -> io::Result<()>,
{
    write_atomically_with(path, |w| write(w).map_err(WriteErrorKind::Io))
}

/// As [`write_atomically`], for writers that can fail for reasons other than I/O.
pub fn write_atomically_with<F>(path: &Path, write: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut BufWriter<&mut File>) -> Result<(), WriteErrorKind>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(WriteErrorKind::NoDirectory(dir.to_path_buf()).at(path));
    }
    if path.is_dir() {
        return Err(WriteErrorKind::Io(io::Error::new(
            io::ErrorKind::IsADirectory,
            "is a directory",
        ))
        .at(path));
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut temp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| WriteErrorKind::Io(e).at(path))?;
    {
        let mut writer = BufWriter::with_capacity(WRITE_BUFFER_BYTES, temp.as_file_mut());
        write(&mut writer).map_err(|k| k.at(path))?;
        writer.flush().map_err(|e| WriteErrorKind::Io(e).at(path))?;
    }
    set_output_permissions(temp.path(), path).map_err(|e| WriteErrorKind::Io(e).at(path))?;
    temp.persist(path)
        .map_err(|e| WriteErrorKind::Io(e.error).at(path))?;
    Ok(())
}

/// Temporary files are created private (0600); a finished output gets the permissions of the
/// file it replaces, or the usual rw-r--r-- for a new one.
fn set_output_permissions(temp: &Path, target: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        const NEW_FILE_MODE: u32 = 0o644;
        let permissions = match std::fs::metadata(target) {
            Ok(existing) => existing.permissions(),
            Err(_) => std::fs::Permissions::from_mode(NEW_FILE_MODE),
        };
        std::fs::set_permissions(temp, permissions)?;
    }
    #[cfg(not(unix))]
    let _ = (temp, target);
    Ok(())
}

/// Writes a whole byte buffer atomically (JSON reports, images).
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomically(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        let err = write_atomically(&path, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("boom"));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn failed_write_keeps_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        std::fs::write(&path, b"old").unwrap();
        write_atomically(&path, |_| Err(io::Error::other("boom"))).unwrap_err();
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
    }

    #[test]
    #[cfg(unix)]
    fn new_files_are_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write_bytes_atomically(&path, b"x").unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o644);
    }

    #[test]
    fn missing_directory_is_named() {
        let err = write_bytes_atomically(Path::new("/nonexistent-dir/x.ply"), b"").unwrap_err();
        assert!(err.to_string().contains("does not exist"), "{err}");
    }
}
