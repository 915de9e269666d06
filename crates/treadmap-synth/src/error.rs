//! Errors of the generator. Each variant says what to change.

use std::path::PathBuf;

/// A tyre description that does not make a valid tyre.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    #[error("inner profile: {0}")]
    Profile(String),
    #[error("thickness: {0}")]
    Thickness(String),
    #[error("tread pattern: {0}")]
    Tread(String),
    #[error("tags: {0}")]
    Tags(String),
    #[error("carcass: {0}")]
    Carcass(String),
    #[error("camera: {0}")]
    Camera(String),
}

/// A scenario item that is not `none`, `plate:D`, `point:D`, `long-cleat:D[:OFFSET]` or
/// `lat-cleat:D`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    #[error(
        "unknown scenario `{0}` (use none, plate:D, point:D, long-cleat:D[:OFFSET] or lat-cleat:D)"
    )]
    UnknownKind(String),
    #[error("scenario `{item}`: {problem}")]
    BadNumber { item: String, problem: String },
    #[error("scenario `{item}` expects {expected}")]
    WrongArity { item: String, expected: String },
    #[error("scenario `{0}` is listed twice")]
    Duplicate(String),
    #[error("no scenarios given (use e.g. none,plate:30)")]
    Empty,
}

/// Anything that stops a generation run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("option {name}: {problem}")]
    Option { name: &'static str, problem: String },
    #[error("scenario {scenario}: {problem}")]
    Load { scenario: String, problem: String },
    #[error(transparent)]
    Write(#[from] treadmap_io::WriteError),
    #[error("{}: {problem}", path.display())]
    Output { path: PathBuf, problem: String },
}

impl SynthError {
    pub(crate) fn option(name: &'static str, problem: impl Into<String>) -> SynthError {
        SynthError::Option {
            name,
            problem: problem.into(),
        }
    }
}
