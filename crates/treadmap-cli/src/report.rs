//! Where a command's report lines go. With `--json -` the JSON report is written to standard
//! output and the lines a user reads go to standard error, so that a pipeline (Python's
//! `subprocess`, MATLAB's `system`) reads the JSON alone.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// The `--json` path that names standard output.
pub const STDOUT: &str = "-";

static LINES_TO_STDERR: AtomicBool = AtomicBool::new(false);

/// Whether `path` names standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == STDOUT
}

/// Sends the report lines to standard error when the JSON report goes to standard output.
pub fn route_for_json(json: Option<&Path>) {
    LINES_TO_STDERR.store(json.is_some_and(is_stdout), Ordering::Relaxed);
}

/// Whether the report lines go to standard error ([`route_for_json`]).
pub fn lines_to_stderr() -> bool {
    LINES_TO_STDERR.load(Ordering::Relaxed)
}

/// Writes a JSON report to `path` (atomically), or to standard output for `-`.
pub fn write_json(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if is_stdout(path) {
        let mut out = std::io::stdout().lock();
        out.write_all(bytes)?;
        out.flush()?;
    } else {
        treadmap_io::write_bytes_atomically(path, bytes)?;
    }
    Ok(())
}

/// What a report line says a JSON report was written to.
pub fn json_destination(path: &Path) -> String {
    if is_stdout(path) {
        "standard output".into()
    } else {
        path.display().to_string()
    }
}

/// A report line: `println!`, or `eprintln!` when the JSON report has standard output.
macro_rules! report {
    ($($arg:tt)*) => {
        if $crate::report::lines_to_stderr() {
            eprintln!($($arg)*)
        } else {
            println!($($arg)*)
        }
    };
}
pub(crate) use report;
