//! Synthetic tyres, loads and measurements with exact ground truth.
//!
//! Empty until the synthetic-data issue lands: the crate exists so that the workspace already
//! shows where generated data comes from.
