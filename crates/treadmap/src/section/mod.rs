//! The 2D cross-section method (the paper's proof of concept): inner and outer curves of a
//! tyre section (bead to bead), a thickness profile baked along the inner curve's normals, and
//! that profile applied to a deformed inner curve to predict its outer curve.
//!
//! - [`curve`] — repeated points dropped, too few points and self-crossings refused.
//! - [`line`] — the fitted inner curve and its arc length from the reference point, on the
//!   inner curve or on a neutral line outside it.
//! - [`nodes`] — node spacing (optionally denser over a range) and nodal normals.
//! - [`polyline`] — normal/outer-polyline crossings, nearest points.
//! - [`bake`], [`apply`], [`compare`] — the method and its error figures.
//! - [`extract`] — curves from a scanned picture of a painted section.
//! - [`synthetic`] — analytic sections with known answers, and pictures of them.

pub mod apply;
pub mod bake;
pub mod compare;
pub mod curve;
mod error;
pub mod extract;
pub mod line;
pub mod nodes;
pub mod polyline;
pub mod profile;
pub mod synthetic;

pub use apply::{ApplyOptions, PredictedNode, Prediction, apply};
pub use bake::{BakeOptions, Baked, DEFAULT_ORIGIN_TOLERANCE_MM, bake};
pub use compare::{
    Comparison, CoverageStats, ErrorStats, InnerLengths, LengthChange, compare, inner_lengths,
};
pub use error::{CurveRole, SectionError, SectionProblem};
pub use line::{SectionLine, Side};
pub use nodes::{DenseRange, NodeSpacing, NormalMethod};
pub use profile::{Profile, ProfileMeta, ProfileNode};
#[cfg(test)]
mod tests;
