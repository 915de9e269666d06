//! The demo writes into a hidden folder inside its output folder and moves the results into
//! place only when the whole run succeeded (replacing the entries of an earlier run of the
//! same names), so a failed or interrupted run leaves the folder as it was.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

pub struct Staging {
    out: PathBuf,
    temp: Option<tempfile::TempDir>,
    /// This run made the output folder (removed again if the run fails).
    created_out: bool,
}

impl Staging {
    pub fn new(out: &Path) -> Result<Staging> {
        if out.is_file() {
            bail!("{}: is a file; give a folder for the demo", out.display());
        }
        let created_out = !out.exists();
        if created_out {
            let parent = match out.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if !parent.is_dir() {
                bail!(
                    "{}: the folder {} does not exist",
                    out.display(),
                    parent.display()
                );
            }
            std::fs::create_dir(out)
                .with_context(|| format!("{}: cannot create", out.display()))?;
        }
        let temp = tempfile::Builder::new()
            .prefix(".treadmap-demo-")
            .tempdir_in(out)
            .with_context(|| format!("{}: cannot write here", out.display()));
        let temp = match temp {
            Ok(t) => t,
            Err(e) => {
                if created_out {
                    let _ = std::fs::remove_dir(out);
                }
                return Err(e);
            }
        };
        Ok(Staging {
            out: out.to_path_buf(),
            temp: Some(temp),
            created_out,
        })
    }

    /// Where the run writes `name` (a file or folder directly inside the output).
    pub fn path(&self, name: &str) -> PathBuf {
        match &self.temp {
            Some(t) => t.path().join(name),
            None => self.out.join(name),
        }
    }

    /// A folder of the run, created.
    pub fn folder(&self, name: &str) -> Result<PathBuf> {
        let path = self.path(name);
        std::fs::create_dir_all(&path)
            .with_context(|| format!("{}: cannot create", path.display()))?;
        Ok(path)
    }

    /// Moves everything written into the output folder, replacing entries of the same names.
    pub fn finish(mut self) -> Result<()> {
        let Some(temp) = self.temp.take() else {
            return Ok(());
        };
        let retired = tempfile::Builder::new()
            .prefix(".treadmap-demo-old-")
            .tempdir_in(&self.out)
            .with_context(|| format!("{}: cannot write here", self.out.display()))?;
        let entries = std::fs::read_dir(temp.path())
            .with_context(|| format!("{}: cannot list", temp.path().display()))?;
        for entry in entries {
            let entry = entry.with_context(|| format!("{}: cannot list", temp.path().display()))?;
            let name = entry.file_name();
            let target = self.out.join(&name);
            if target.exists() {
                std::fs::rename(&target, retired.path().join(&name))
                    .with_context(|| format!("{}: cannot replace", target.display()))?;
            }
            std::fs::rename(entry.path(), &target)
                .with_context(|| format!("{}: cannot move into place", target.display()))?;
        }
        self.created_out = false;
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            drop(temp);
            if self.created_out {
                let _ = std::fs::remove_dir(&self.out);
            }
        }
    }
}
