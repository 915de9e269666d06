//! treadmap: estimate the deformed outer tread of a loaded tyre from a measurement of its
//! inner surface.
//!
//! The modules follow the pipeline:
//!
//! 1. [`geometry`] — the data: point clouds, triangle meshes, tags, cross-section curves (mm).
//! 2. [`units`] — millimetres everywhere; recognising scans that were saved in metres.
//! 3. [`spatial`] — BVH over mesh triangles: exact signed closest points, first-hit rays.
//! 4. [`compare`] — an estimate against a measured outside: ICP, signed distances, statistics.
//! 5. [`contact`] — the contact patch of an estimate on a flat obstacle: plane, net and gross
//!    area in a tolerance band and in the real-contact band, clearance, print comparison.
//!
//! Later stages (frame fit, chart, bake, apply, compare, contact) are added as modules in that
//! order. This crate does no file I/O and no printing: see `treadmap-io` and the `treadmap`
//! binary.

pub mod compare;
pub mod contact;
pub mod geometry;
pub mod spatial;
pub mod units;

pub use geometry::{
    Bounds, Curve2, Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TagSetError,
    TriangleMesh, Vector,
};
