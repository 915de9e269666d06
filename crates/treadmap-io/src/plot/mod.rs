//! Charts made of lines, points and bars (as opposed to rasters, see [`crate::image`]): the
//! section figure (SVG or PNG) and the histogram of signed distances, with the bundled font.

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
mod histogram;

pub use histogram::{HistogramPlot, Marker, render_histogram};
