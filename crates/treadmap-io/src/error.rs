use std::fmt;
use std::path::{Path, PathBuf};
use treadmap::TagSetError;

/// A file could not be read. Displays as one line: `FILE: what is wrong`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct ReadError {
    pub path: PathBuf,
    pub kind: ReadErrorKind,
}

/// What was wrong with a file, without its name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadErrorKind {
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    #[error("is a directory, not a file")]
    IsDirectory,
    #[error("file is empty")]
    Empty,
    #[error("unknown file type (use .ply, .obj, .stl, .xyz, .csv or .txt)")]
    UnknownFormat,
    #[error("truncated: {0}")]
    Truncated(String),
    #[error("{0}")]
    Malformed(String),
    #[error("line {line}: {message}")]
    Line { line: usize, message: String },
    #[error("face {face} uses vertex {index}, but there are only {vertices} vertices")]
    FaceIndexOutOfRange {
        face: usize,
        index: i64,
        vertices: usize,
    },
    #[error("vertex {index} has a non-finite coordinate (NaN or infinity)")]
    NonFinite { index: usize },
    #[error(transparent)]
    Tags(#[from] TagSetError),
}

impl ReadErrorKind {
    pub(crate) fn malformed(message: impl fmt::Display) -> Self {
        ReadErrorKind::Malformed(message.to_string())
    }

    pub(crate) fn line(line: usize, message: impl fmt::Display) -> Self {
        ReadErrorKind::Line {
            line,
            message: message.to_string(),
        }
    }

    pub(crate) fn at(self, path: &Path) -> ReadError {
        ReadError {
            path: path.to_path_buf(),
            kind: self,
        }
    }
}

/// A file could not be written. Nothing was left at `path` (writes go to a temporary file
/// that is renamed into place only when complete).
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    pub kind: WriteErrorKind,
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteErrorKind {
    #[error("cannot write: {0}")]
    Io(#[from] std::io::Error),
    #[error("unknown output type (use .ply, .obj, .stl, .xyz, .csv or .txt)")]
    UnknownFormat,
    #[error("{0}")]
    CannotHold(String),
    #[error("directory {0} does not exist")]
    NoDirectory(PathBuf),
}

impl WriteErrorKind {
    pub(crate) fn at(self, path: &Path) -> WriteError {
        WriteError {
            path: path.to_path_buf(),
            kind: self,
        }
    }
}
