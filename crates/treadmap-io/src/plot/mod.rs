//! Charts (as opposed to rasters, see [`crate::image`]): the histogram of signed distances.

mod histogram;

pub use histogram::{HistogramPlot, Marker, render_histogram};
