//! The (u, v) chart on the inner surface (SPEC §2, "The chart").
//!
//! `u` is arc length along the centreline (the curve on the surface through the tags) from
//! the lowest tag id; `v` is arc length inside the meridian section at `u`, 0 on the
//! centreline, positive towards +z. The same code finds the chart on a reference mesh
//! ([`ChartFitter::fit_reference`]) and the same nodes again on a measured, deformed,
//! partial cloud ([`ChartFitter::fit_nodes`], used by `apply`). Everything is in the wheel
//! frame (mm).

mod build;
mod centreline;
mod grid;
pub mod pspline;
pub mod section;
mod sources;
#[cfg(test)]
pub(crate) mod testkit;
#[cfg(test)]
mod tests;

pub use build::{ChartError, ChartFitter, NodesSummary, estimate_pole};
pub use centreline::{Centreline, Interp1};
pub use grid::{
    Chart, ChartGrid, ChartNodes, ChartParams, NodeStatus, NormalMode, TagAnchor, TagChartPosition,
    nan_as_null,
};
pub use section::{SectionFitParams, SectionPole};
pub use sources::{ChartSurface, SectorIndex};
