//! Apply: estimate the deformed outer tread from a measured inner surface.

pub mod deformed_chart;
pub mod fast_math;
pub mod polar_profile;
pub mod register;
pub mod surface_grid;

#[cfg(test)]
mod tests;
