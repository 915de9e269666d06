//! Apply: estimate the deformed outer tread from a measured inner surface (SPEC §2,
//! "Apply").
//!
//! [`Estimator`] is built once per map; [`Estimator::estimate_into`] then runs frame after
//! frame without reallocating: register the measurement ([`register`]), bin and smooth the
//! cloud as a height field over the reference profile ([`surface_grid`], [`polar_profile`]),
//! find the map's nodes again on it ([`deformed_chart`], its centreline where the tags moved
//! along the axle: [`centreline_shift`]), move them along their rows as the
//! centreline stretched ([`row_strain`]), mend the normals at the rims of holes
//! ([`rim_normals`]), carry them to a finer map's nodes ([`fine_nodes`]) and offset them, or carry the reference outer mesh
//! through the deformation ([`shell`]); a given rigid obstacle stops the rubber
//! ([`obstacle`]) and, for the shell, the lug walls beside it bulge ([`bulge`]).

pub mod bulge;
pub mod centreline_shift;
pub mod deformed_chart;
mod estimator;
pub mod fast_math;
pub mod fine_nodes;
pub mod node_buffers;
pub mod obstacle;
pub mod polar_profile;
pub mod register;
pub mod rim_normals;
pub mod row_strain;
pub mod shell;
pub mod surface_grid;

pub use deformed_chart::SectionTurn;
pub use estimator::{
    ApplyError, ApplySettings, Estimate, EstimateSummary, Estimator, FrameEstimate, Method,
    node_mesh,
};
pub use obstacle::{COMPRESSION_FIELD, Obstacle, ObstacleCutsLiner, PressSummary};
pub use row_strain::RowAnchor;

/// The whole turns round the tyre in the u difference `d` (0 without a circumference).
fn whole_turns(d: f64, circumference: f64) -> f64 {
    if circumference > 0.0 {
        (d / circumference).round()
    } else {
        0.0
    }
}

/// The u difference `d` taken round the tyre to within half a turn of 0; to the last bit as
/// it was when it is already there.
pub(crate) fn wrap_half_turn(d: f64, circumference: f64) -> f64 {
    d - whole_turns(d, circumference) * circumference
}

/// `u` moved by whole turns to within half a turn of `reference` (a view is far less than a
/// turn: its u unwrapped round one of its own); to the last bit as it was when it is already
/// there.
pub(crate) fn unwrap_near(u: f64, reference: f64, circumference: f64) -> f64 {
    u - whole_turns(u - reference, circumference) * circumference
}

#[cfg(test)]
mod tests;
