//! A run that writes a folder of results assembles them in a hidden folder inside the output
//! folder and moves them into place only when the whole run succeeded (replacing the entries
//! of an earlier run of the same names), so a failed or interrupted run leaves the output
//! folder as it was. `treadmap synth` and `treadmap demo` both write this way.

use std::path::{Path, PathBuf};

/// Why the output folder could not be prepared or filled: `path: problem`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct StagingError {
    pub path: PathBuf,
    pub problem: String,
}

fn staging_error(path: &Path, problem: impl std::fmt::Display) -> StagingError {
    StagingError {
        path: path.to_path_buf(),
        problem: problem.to_string(),
    }
}

/// The hidden folder a run writes into, and the output folder it moves the results to.
pub struct StagedOutput {
    out: PathBuf,
    temp: Option<tempfile::TempDir>,
    /// This run made the output folder (removed again if the run fails).
    created_out: bool,
}

impl StagedOutput {
    /// Prepares `out` (made if missing, its parent must exist); the hidden folder is named
    /// `prefix…`. `what` names the output in the error for a file given as `out` ("give a
    /// folder for {what}").
    pub fn new(out: &Path, prefix: &str, what: &str) -> Result<StagedOutput, StagingError> {
        if out.is_file() {
            return Err(staging_error(
                out,
                format!("is a file; give a folder for {what}"),
            ));
        }
        let created_out = !out.exists();
        if created_out {
            let parent = match out.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if !parent.is_dir() {
                return Err(staging_error(
                    out,
                    format!("the folder {} does not exist", parent.display()),
                ));
            }
            std::fs::create_dir(out)
                .map_err(|e| staging_error(out, format!("cannot create: {e}")))?;
        }
        match tempfile::Builder::new().prefix(prefix).tempdir_in(out) {
            Ok(temp) => Ok(StagedOutput {
                out: out.to_path_buf(),
                temp: Some(temp),
                created_out,
            }),
            Err(e) => {
                if created_out {
                    let _ = std::fs::remove_dir(out);
                }
                Err(staging_error(out, format!("cannot write here: {e}")))
            }
        }
    }

    /// Where the run writes `name` (a file or folder directly inside the output).
    pub fn path(&self, name: &str) -> PathBuf {
        match &self.temp {
            Some(t) => t.path().join(name),
            None => self.out.join(name),
        }
    }

    /// Moves everything written into the output folder, replacing entries of the same names
    /// (the old ones are deleted with the hidden folder).
    pub fn finish(mut self) -> Result<(), StagingError> {
        let Some(temp) = self.temp.take() else {
            return Ok(());
        };
        let retired = tempfile::Builder::new()
            .prefix(".treadmap-old-")
            .tempdir_in(&self.out)
            .map_err(|e| staging_error(&self.out, format!("cannot write here: {e}")))?;
        let list_error =
            |e: std::io::Error| staging_error(temp.path(), format!("cannot list: {e}"));
        for entry in std::fs::read_dir(temp.path()).map_err(list_error)? {
            let name = entry.map_err(list_error)?.file_name();
            let target = self.out.join(&name);
            if target.exists() {
                std::fs::rename(&target, retired.path().join(&name))
                    .map_err(|e| staging_error(&target, format!("cannot replace: {e}")))?;
            }
            std::fs::rename(temp.path().join(&name), &target)
                .map_err(|e| staging_error(&target, format!("cannot move into place: {e}")))?;
        }
        self.created_out = false;
        Ok(())
    }
}

impl Drop for StagedOutput {
    /// A run that did not finish: remove the hidden folder, and the output folder if this run
    /// made it (it is empty then).
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            drop(temp);
            if self.created_out {
                let _ = std::fs::remove_dir(&self.out);
            }
        }
    }
}
