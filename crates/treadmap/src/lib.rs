//! treadmap: estimate the deformed outer tread of a loaded tyre from a measurement of its
//! inner surface.
//!
//! The modules follow the pipeline (scan → frame fit → bake → apply → compare → contact):
//!
//! - [`geometry`], [`units`] — the data: point clouds, triangle meshes, tags, cross-section
//!   curves, in millimetres; recognising scans saved in metres.
//! - [`frame`], [`chart`], [`bake`], [`scan`] — the wheel frame from the tags, the (u, v)
//!   chart on the inner surface, the baked tread thickness map, inner/outer split of a scan.
//! - [`apply`] — a measured, deformed inner surface in, the deformed outer tread out: tag
//!   registration, the chart found again on the cloud frame after frame, map/shell/constant.
//! - [`spatial`] — BVH over mesh triangles: exact signed closest points, first-hit rays.
//! - [`spline`] — parametric C² cubic splines (2D and 3D) with arc length and its inverse.
//! - [`compare`] — an estimate against a measured outside: ICP, signed distances, statistics.
//! - [`contact`] — the contact patch of an estimate on a flat obstacle: plane, net and gross
//!   area in a tolerance band and in the real-contact band, clearance, print comparison.
//! - [`parallel`] — parallel sums that come out the same to the bit on every run.
//! - [`section`] — the 2D method on cross-section curves: bake a thickness profile, apply it
//!   to a deformed section, compare; curves from scanned section pictures.
//!
//! This crate does no file I/O and no printing: see `treadmap-io` and the `treadmap` binary.

pub mod apply;
pub mod bake;
pub mod chart;
pub mod compare;
pub mod contact;
pub mod frame;
pub mod geometry;
pub mod parallel;
pub mod scan;
pub mod section;
pub mod spatial;
pub mod spline;
pub mod units;

pub use geometry::{
    Bounds, Curve2, Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TagSetError,
    TriangleMesh, Vector, is_finite_point,
};
