//! The demo writes into a hidden folder inside its output folder and moves the results into
//! place only when the whole run succeeded (replacing the entries of an earlier run of the
//! same names), so a failed or interrupted run leaves the folder as it was
//! ([`treadmap_io::StagedOutput`], which `synth` uses too).

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use treadmap_io::StagedOutput;

pub struct Staging(StagedOutput);

impl Staging {
    pub fn new(out: &Path) -> Result<Staging> {
        Ok(Staging(StagedOutput::new(
            out,
            ".treadmap-demo-",
            "the demo",
        )?))
    }

    /// Where the run writes `name` (a file or folder directly inside the output).
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.path(name)
    }

    /// A folder of the run, created.
    pub fn folder(&self, name: &str) -> Result<PathBuf> {
        let path = self.path(name);
        std::fs::create_dir_all(&path)
            .with_context(|| format!("{}: cannot create", path.display()))?;
        Ok(path)
    }

    /// Moves everything written into the output folder, replacing entries of the same names.
    pub fn finish(self) -> Result<()> {
        Ok(self.0.finish()?)
    }
}
