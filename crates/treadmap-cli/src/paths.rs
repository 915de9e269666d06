//! Checks on output paths shared by every command.

use anyhow::{Result, bail};
use std::collections::HashSet;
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
    ensure_none_is_input([output], inputs)
}

/// [`ensure_not_input`] for many outputs (a folder of estimates, one per input frame): the
/// inputs are resolved once, not once per output.
pub fn ensure_none_is_input<'a>(
    outputs: impl IntoIterator<Item = &'a Path>,
    inputs: &[&Path],
) -> Result<()> {
    let inputs: HashSet<PathBuf> = inputs.iter().filter_map(|p| canonical(p)).collect();
    for output in outputs {
        if canonical(output).is_some_and(|out| inputs.contains(&out)) {
            bail!(
                "{}: output would overwrite the input file; choose another output name",
                output.display()
            );
        }
    }
    Ok(())
}
