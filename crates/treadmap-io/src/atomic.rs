//! Every output is written to a temporary file beside its target and renamed into place when
//! complete, so a failed command leaves no partial file and never a half-overwritten one.
//!
//! Two targets are not files to replace: a stream (`/dev/null`, `/dev/stdout`, a named pipe)
//! is written straight into, since renaming a file over it would replace the device itself
//! (as root, `/dev/null` became a regular file); and a symbolic link is followed, so that its
//! target is replaced and the link kept.

use crate::error::{WriteError, WriteErrorKind};
use std::fs::{File, OpenOptions};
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
    // Errors name the path as given; the file replaced is a link's target.
    let given = path;
    let followed = std::fs::symlink_metadata(path)
        .is_ok_and(|m| m.file_type().is_symlink())
        .then(|| std::fs::canonicalize(path).ok())
        .flatten();
    let path = followed.as_deref().unwrap_or(path);
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
        && !meta.is_dir()
    {
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| WriteErrorKind::Io(e).at(given))?;
        return fill(&mut file, write, given);
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(WriteErrorKind::NoDirectory(dir.to_path_buf()).at(given));
    }
    if path.is_dir() {
        return Err(WriteErrorKind::Io(io::Error::new(
            io::ErrorKind::IsADirectory,
            "is a directory",
        ))
        .at(given));
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut temp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| WriteErrorKind::Io(e).at(given))?;
    fill(temp.as_file_mut(), write, given)?;
    set_output_permissions(temp.path(), path).map_err(|e| WriteErrorKind::Io(e).at(given))?;
    temp.persist(path)
        .map_err(|e| WriteErrorKind::Io(e.error).at(given))?;
    Ok(())
}

/// Writes `file` through `write` and a buffer, flushed; errors name `given`.
fn fill<F>(file: &mut File, write: F, given: &Path) -> Result<(), WriteError>
where
    F: FnOnce(&mut BufWriter<&mut File>) -> Result<(), WriteErrorKind>,
{
    let mut writer = BufWriter::with_capacity(WRITE_BUFFER_BYTES, file);
    write(&mut writer).map_err(|k| k.at(given))?;
    writer.flush().map_err(|e| WriteErrorKind::Io(e).at(given))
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
    #[cfg(unix)]
    fn a_named_pipe_is_written_into_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let pipe = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&pipe).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("skipped: mkfifo is not available");
            return;
        }
        let reader = {
            let pipe = pipe.clone();
            std::thread::spawn(move || std::fs::read(pipe).unwrap())
        };
        write_bytes_atomically(&pipe, b"through the pipe").unwrap();
        // Before joining: a reader of a replaced pipe would wait for a writer for ever.
        use std::os::unix::fs::FileTypeExt;
        let kind = std::fs::symlink_metadata(&pipe).unwrap().file_type();
        assert!(kind.is_fifo(), "the pipe was replaced: {kind:?}");
        assert_eq!(reader.join().unwrap(), b"through the pipe");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    #[cfg(unix)]
    fn a_symbolic_link_keeps_linking_to_the_file_written() {
        let dir = tempfile::tempdir().unwrap();
        let (target, link) = (dir.path().join("target.txt"), dir.path().join("link.txt"));
        std::fs::write(&target, b"old").unwrap();
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_bytes_atomically(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A failed write through it leaves both as they were, the error naming the link.
        let err = write_atomically(&link, |_| Err(io::Error::other("boom"))).unwrap_err();
        assert!(err.to_string().contains("link.txt"), "{err}");
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn missing_directory_is_named() {
        let err = write_bytes_atomically(Path::new("/nonexistent-dir/x.ply"), b"").unwrap_err();
        assert!(err.to_string().contains("does not exist"), "{err}");
    }
}
