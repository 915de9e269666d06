//! Figures made of lines and points (the section figure), as SVG or PNG, with the bundled font.

mod section;

pub use section::{SectionFigure, render_section_figure, write_section_figure};

use crate::error::WriteError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    #[error("{}: unknown figure type (use .svg or .png)", .0.display())]
    UnknownFormat(PathBuf),
    #[error("drawing failed: {0}")]
    Drawing(String),
    #[error(transparent)]
    Write(#[from] WriteError),
}
