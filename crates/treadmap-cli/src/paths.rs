//! Checks on output paths shared by every command.

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// The canonical form of a path that may not exist yet (its directory must).
fn canonical(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(parent.canonicalize().ok()?.join(path.file_name()?))
}

/// Refuses an output that is one of the command's inputs: no command overwrites its input.
pub fn ensure_not_input(output: &Path, inputs: &[&Path]) -> Result<()> {
    let Some(out) = canonical(output) else {
        return Ok(());
    };
    for input in inputs {
        if canonical(input).as_deref() == Some(out.as_path()) {
            bail!(
                "{}: output would overwrite the input file; choose another output name",
                output.display()
            );
        }
    }
    Ok(())
}
