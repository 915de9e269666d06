//! Validation of an estimate against a measured outside (SPEC §2 `compare`): fine alignment
//! by point-to-plane ICP, then — separately — signed cloud-to-mesh distances, their statistics
//! and histogram, and a (u, v) raster of them for the heat map. The same measurement also fits
//! apply's section turn for a tyre ([`fit_section_turn`]).

pub mod distances;
pub mod histogram;
pub mod icp;
pub mod section_turn;
pub mod stats;
pub mod uv_raster;

#[cfg(test)]
pub(crate) mod test_surfaces;

pub use distances::{DistanceSample, ExclusionCounts, signed_distances};
pub use histogram::Histogram;
pub use icp::{
    IcpError, IcpParams, IcpResult, RegistrationEvaluation, RobustKernel, evaluate_registration,
    register_point_to_plane,
};
pub use section_turn::{TurnFit, TurnFitError, TurnFitSettings, TurnTrial, fit_section_turn};
pub use stats::DistanceStats;
pub use uv_raster::{UvRaster, rasterise_uv};
